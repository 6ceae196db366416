"""Quality curation (§3.3, App. A.5): L1 per frame, L2 per dataset, L3 per episode by a VLM."""
