"""Export: curated episodes as LeRobot v3.0 datasets, and the training-mix manifests."""
