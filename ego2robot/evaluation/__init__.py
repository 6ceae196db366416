"""Stage outputs measured against recorded ground truth (no I/O: arrays in, figures out)."""
