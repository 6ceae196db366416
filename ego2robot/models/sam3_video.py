"""SAM 3 video person masks (``masks.segmenter: sam3``), App. A.4 Arm segmentation.

``transformers`` runs the model; this module only feeds it one A.4 chunk at a time and
turns its per-object masks into one person mask per frame:

- **text** (the paper's way): ``Sam3VideoModel`` with ``masks.text_prompt`` ("person"). It
  detects every instance of the concept on each frame it visits and tracks them; the run
  starts at the chunk's anchor frame (A.4: the middle one) and goes forward to the chunk's
  end, then backward to its start, so the anchor's detections seed both directions.
- **points**: ``Sam3TrackerVideoModel`` prompted with the tracked hand keypoints (wrist and
  the five finger bases, as positive clicks, one object per hand) on the tracked frame
  nearest the anchor, propagated both ways. It follows exactly the tracked arms, where the
  text prompt also finds other people.
- **text+points**: the union of both.

A frame's mask is the union of all objects' masks (every instance of "person" is the
person to remove). Settings (``masks.settings.sam3``): ``checkpoint`` (a local folder
holding what ``save_pretrained`` wrote for ``facebook/sam3``), ``prompt``
(text / points / text+points), ``device`` (auto/cpu/cuda), ``dtype`` (auto: bfloat16 on
CUDA, float32 on the CPU).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ego2robot.errors import ConfigError, ShapeError
from ego2robot.models import loading

KEY = "masks.settings.sam3"
MODEL_TYPES = ("sam3_video",)  # config.json model_type of facebook/sam3
PROMPTS = ("text", "points", "text+points")
# Keypoints clicked per hand (MediaPipe/MANO order): the wrist and the five finger bases,
# which stay on the hand in every pose (finger tips leave it in a grasp's occlusions).
CLICK_KEYPOINTS = (0, 1, 5, 9, 13, 17)


class Sam3VideoSegmenter:
    """``segment(frames (n, H, W, 3) uint8, prompt, anchor, points=None) → (n, H, W) bool``.

    ``points``: side → (n, k, 2) pixel coordinates of the tracked hand keypoints (NaN where
    the hand is not tracked), used by the ``points`` prompt (:attr:`wants_points`)."""

    def __init__(self, settings: dict[str, Any]) -> None:
        self.prompt = str(settings.get("prompt", "text"))
        if self.prompt not in PROMPTS:
            raise ConfigError(f"{KEY}.prompt", f"expected one of {', '.join(PROMPTS)}, got {self.prompt!r}")
        transformers = loading.transformers_module(KEY)
        import torch

        self.torch = torch
        folder = loading.checkpoint_folder(settings, KEY, MODEL_TYPES)
        self.device = loading.resolve_device(str(settings.get("device", "auto")), KEY)
        self.dtype = loading.resolve_dtype(str(settings.get("dtype", "auto")), self.device, KEY, "bfloat16")
        self.wants_points = self.prompt != "text"
        if self.prompt != "points":
            self.text_processor = loading.load_pretrained(transformers.Sam3VideoProcessor, folder, KEY)
            self.text_model = loading.load_pretrained(transformers.Sam3VideoModel, folder, KEY, dtype=self.dtype)
            self.text_model.to(self.device).eval()
        if self.wants_points:
            self.point_processor = loading.load_pretrained(transformers.Sam3TrackerVideoProcessor, folder, KEY)
            self.point_model = loading.load_pretrained(
                transformers.Sam3TrackerVideoModel, folder, KEY, dtype=self.dtype
            )
            self.point_model.to(self.device).eval()

    def __call__(
        self, frames: np.ndarray, prompt: str, anchor: int, points: dict[str, np.ndarray] | None = None
    ) -> np.ndarray:
        frames = np.asarray(frames)
        if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
            raise ShapeError("frames", "(n, H, W, 3) uint8", frames.shape)
        n, height, width = frames.shape[:3]
        if not 0 <= anchor < n:
            raise ValueError(f"anchor frame {anchor} outside the chunk of {n} frames")
        masks = np.zeros((n, height, width), bool)
        if self.prompt != "points":
            masks |= self._text_masks(frames, prompt, anchor)
        if self.wants_points and points:
            masks |= self._point_masks(frames, anchor, points)
        return masks

    def _session(self, processor: Any, frames: np.ndarray) -> Any:
        return processor.init_video_session(
            video=list(frames), inference_device=self.device, video_storage_device="cpu", dtype=self.dtype
        )

    def _text_masks(self, frames: np.ndarray, prompt: str, anchor: int) -> np.ndarray:
        torch, processor, model = self.torch, self.text_processor, self.text_model
        masks = np.zeros(frames.shape[:3], bool)
        session = processor.add_text_prompt(self._session(processor, frames), prompt)
        with torch.inference_mode():
            for reverse in (False, True):
                for output in model.propagate_in_video_iterator(
                    inference_session=session, start_frame_idx=anchor, reverse=reverse
                ):
                    objects = processor.postprocess_outputs(session, output)["masks"]
                    if len(objects):
                        masks[output.frame_idx] |= objects.any(dim=0).cpu().numpy()
        return masks

    def _point_masks(self, frames: np.ndarray, anchor: int, points: dict[str, np.ndarray]) -> np.ndarray:
        torch, processor, model = self.torch, self.point_processor, self.point_model
        n, height, width = frames.shape[:3]
        masks = np.zeros((n, height, width), bool)
        start, clicks = prompt_frame(points, anchor, (height, width))
        if start is None:
            return masks  # no hand tracked in this chunk: nothing to click on
        session = self._session(processor, frames)
        processor.add_inputs_to_inference_session(
            session,
            frame_idx=start,
            obj_ids=list(range(1, len(clicks) + 1)),
            input_points=[[c.tolist() for c in clicks]],
            input_labels=[[[1] * len(c) for c in clicks]],
        )
        with torch.inference_mode():
            model(inference_session=session, frame_idx=start)
            for reverse in (False, True):
                for output in model.propagate_in_video_iterator(session, start_frame_idx=start, reverse=reverse):
                    (objects,) = processor.post_process_masks(
                        [output.pred_masks], original_sizes=[[height, width]], binarize=True
                    )
                    masks[output.frame_idx] |= objects.reshape(-1, height, width).any(dim=0).cpu().numpy()
        return masks


def prompt_frame(
    points: dict[str, np.ndarray], anchor: int, size: tuple[int, int]
) -> tuple[int | None, list[np.ndarray]]:
    """The frame to click on and the clicks: the frame nearest ``anchor`` where the most
    hands have all of :data:`CLICK_KEYPOINTS` finite and inside the image, and per such
    hand a (k, 2) array of pixel coordinates. ``(None, [])`` when no frame qualifies."""
    height, width = size
    usable: dict[str, np.ndarray] = {}
    for side, uv in points.items():
        uv = np.asarray(uv, float)[:, CLICK_KEYPOINTS]
        inside = (
            np.isfinite(uv).all(axis=2)
            & (uv[..., 0] >= 0)
            & (uv[..., 0] < width)
            & (uv[..., 1] >= 0)
            & (uv[..., 1] < height)
        )
        usable[side] = inside.all(axis=1)
    if not usable:
        return None, []
    count = np.sum(list(usable.values()), axis=0)
    if not count.any():
        return None, []
    frames = np.flatnonzero(count == count.max())
    start = int(frames[np.argmin(np.abs(frames - anchor))])
    clicks = [np.asarray(points[side], float)[start, CLICK_KEYPOINTS] for side in sorted(usable) if usable[side][start]]
    return start, clicks


def make_segmenter(settings: dict[str, Any]) -> Sam3VideoSegmenter:
    """Entry point ``ego2robot.segmenters: sam3``."""
    return Sam3VideoSegmenter(settings)
