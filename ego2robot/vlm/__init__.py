"""The OpenAI-compatible chat client of the VLM steps (A.2 subtask segmentation, A.5 L3)."""
