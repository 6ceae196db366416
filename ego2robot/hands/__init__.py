"""Path B hand poses from raw video (App. A.1): per-frame detections lifted to metric 3D,
filtered by the person mask, associated to left/right over time, jump-filtered."""
