"""Depth Anything scene depth (``depth.estimator: depth_anything``), App. A.4 Compositing.

``transformers`` runs the model (``AutoModelForDepthEstimation``: Depth Anything V1/V2 and
their metric fine-tunes) with its own image processor from the same folder
(``AutoImageProcessor``: resize to a multiple of the 14-px patch, ImageNet normalisation)
and ``post_process_depth_estimation`` back to the frame's size.

What comes out depends on the checkpoint's ``depth_estimation_type``:

- ``relative`` (the V2 ``-hf`` releases): affine-invariant *inverse* depth d. The stage
  fits s·d + t ≈ 1 / z_plane on the support plane's pixels and returns z = 1 / (s·d + t)
  (:func:`ego2robot.visual.depth.align_disparity_to_plane`), so the model's shift is
  removed before inverting.
- ``metric`` (the ``Metric-Indoor``/``-Outdoor`` fine-tunes): depth in metres, used as is.

Settings (``depth.settings.depth_anything``): ``checkpoint`` (local folder), ``device``
(auto/cpu/cuda), ``dtype`` (auto: float16 on CUDA, float32 on the CPU).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ego2robot.errors import InputError
from ego2robot.models import loading

KEY = "depth.settings.depth_anything"
MODEL_TYPES = ("depth_anything",)  # config.json model_type of V1, V2 and their metric fine-tunes


class DepthAnythingDepth:
    """RGB (H, W, 3) uint8 → (H, W) float32: inverse depth up to scale and shift for a
    relative checkpoint (``disparity``), metres for a metric one."""

    def __init__(self, settings: dict[str, Any]) -> None:
        transformers = loading.transformers_module(KEY)
        import torch

        folder = loading.checkpoint_folder(settings, KEY, MODEL_TYPES)
        self.torch = torch
        self.device = loading.resolve_device(str(settings.get("device", "auto")), KEY)
        self.dtype = loading.resolve_dtype(str(settings.get("dtype", "auto")), self.device, KEY, "float16")
        self.processor = loading.load_pretrained(transformers.AutoImageProcessor, folder, KEY)
        self.model = loading.load_pretrained(transformers.AutoModelForDepthEstimation, folder, KEY, dtype=self.dtype)
        self.model.to(self.device).eval()
        kind = getattr(self.model.config, "depth_estimation_type", "relative")
        self.relative = kind != "metric"
        self.disparity = self.relative  # Depth Anything's relative output is inverse depth

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        rgb = np.ascontiguousarray(rgb, np.uint8)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise InputError("depth_anything", f"expected an (H, W, 3) RGB frame, got shape {rgb.shape}")
        torch = self.torch
        inputs = self.processor(images=rgb, return_tensors="pt")
        pixels = inputs["pixel_values"].to(self.device, self.dtype)
        with torch.inference_mode():
            outputs = self.model(pixel_values=pixels)
        outputs.predicted_depth = outputs.predicted_depth.float()
        (result,) = self.processor.post_process_depth_estimation(outputs, target_sizes=[rgb.shape[:2]])
        depth = result["predicted_depth"].cpu().numpy().astype(np.float32)
        if depth.shape != rgb.shape[:2]:
            raise InputError("depth_anything", f"returned shape {depth.shape} for a frame of {rgb.shape[:2]}")
        return depth


def make_depth_model(settings: dict[str, Any]) -> DepthAnythingDepth:
    """Entry point ``ego2robot.depth_models: depth_anything``."""
    return DepthAnythingDepth(settings)
