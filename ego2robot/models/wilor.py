"""WiLoR hands (``hands.estimator: wilor``): a WiLoR-class per-frame estimator for Path B.

WiLoR (Potamias et al., 2025) finds hands with a YOLO detector and regresses MANO in each
crop; it is robust where MediaPipe's palm detector is not (small, partial, gloved and
motion-blurred hands). Its maintained packaging is ``wilor-mini``
(github.com/warmshao/WiLoR-mini, ``pip install git+https://github.com/warmshao/WiLoR-mini``;
it is not on PyPI), whose ``WiLorHandPose3dEstimationPipeline`` this adapter drives. That
pipeline downloads any weight file it does not find, so the adapter checks all four first
and switches the hub offline: nothing is ever fetched.

Per frame (an (H, W, 3) RGB uint8 image, passed to the detector as the pipeline's own
``predict`` passes it):

1. ``pipeline.hand_detector(image, conf=detection_confidence)`` (ultralytics) gives boxes
   [x1, y1, x2, y2, confidence, class], class 1 = a right hand, 0 = a left one — the
   person's hands, since head-camera footage is not mirrored;
2. ``pipeline.predict_with_bboxes(image, boxes, is_rights, rescale_factor=...)`` regresses
   MANO in each crop and returns its 21 joints in OpenPose order, in metres in camera-aligned
   axes (x right, y down, z forward; left hands already mirrored back), and their
   projection into the image;
3. each hand becomes a :class:`~ego2robot.hands.detection.Detection`: ``keypoints_2d`` =
   ``pred_keypoints_2d``, ``shape_m`` = ``pred_keypoints_3d`` minus its wrist, ``score`` =
   the detector's confidence. WiLoR's own translation (``pred_cam_t_full``, from an assumed
   5000 px focal length at 256 px) is not used: the stage lifts the shape with the source's K.

Settings (``hands.settings.wilor``): ``weights`` (the folder holding ``pretrained_models/``
with ``wilor_final.ckpt``, ``detector.pt``, ``mano_mean_params.npz`` and ``MANO_RIGHT.pkl``;
MANO's file is a pickle that ``smplx`` unpickles — use the copy from mano.is.tue.mpg.de),
``device`` (auto/cpu/cuda), ``dtype`` (auto = float16 on CUDA as WiLoR-mini runs it, float32
on the CPU), ``detection_confidence``, ``rescale_factor`` (crop side over box side).
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.errors import ConfigError, ShapeError
from ego2robot.hands.detection import Detection
from ego2robot.models import loading

KEY = "hands.settings.wilor"
PIPELINE_MODULE = "wilor_mini.pipelines.wilor_hand_pose3d_estimation_pipeline"
WEIGHT_FILES = ("wilor_final.ckpt", "detector.pt", "mano_mean_params.npz", "MANO_RIGHT.pkl")


def weights_folder(settings: dict[str, Any]) -> Path:
    """The folder WiLoR-mini calls ``wilor_pretrained_dir`` (it holds ``pretrained_models/``),
    checked to hold every weight file; ``weights`` may also name ``pretrained_models`` itself."""
    value = settings.get("weights")
    if not value:
        raise ConfigError(f"{KEY}.weights", "no local weights folder given (nothing is downloaded)")
    folder = Path(os.path.expandvars(os.path.expanduser(str(value))))
    if folder.name == "pretrained_models" and not (folder / "pretrained_models").is_dir():
        folder = folder.parent
    if not folder.is_dir():
        raise ConfigError(f"{KEY}.weights", f"weights folder not found: {folder}")
    missing = [name for name in WEIGHT_FILES if not (folder / "pretrained_models" / name).is_file()]
    if missing:
        raise ConfigError(f"{KEY}.weights", f"{folder}/pretrained_models lacks {', '.join(missing)}")
    return folder


def detections_from_wilor(boxes: np.ndarray, outputs: list[dict[str, Any]]) -> list[Detection]:
    """Detections of one frame from the detector's (N, 6) boxes [x1, y1, x2, y2, conf, class]
    and ``predict_with_bboxes``'s N outputs (see the module docstring)."""
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 6)
    if len(outputs) != len(boxes):
        raise ShapeError("WiLoR outputs", f"one per box ({len(boxes)})", (len(outputs),))
    found = []
    for box, out in zip(boxes, outputs):
        preds = out["wilor_preds"]
        uv = np.asarray(preds["pred_keypoints_2d"], dtype=float).reshape(-1, 2)
        joints = np.asarray(preds["pred_keypoints_3d"], dtype=float).reshape(-1, 3)
        if uv.shape != (21, 2) or joints.shape != (21, 3):
            raise ShapeError("WiLoR keypoints", "(21, 2) and (21, 3)", uv.shape + joints.shape)
        label = "right" if int(round(float(box[5]))) == 1 else "left"
        found.append(Detection(keypoints_2d=uv, label=label, score=float(box[4]), shape_m=joints - joints[0]))
    return found


class WiLoRHands:
    """The per-frame estimator: ``estimator(rgb) → list[Detection]``."""

    def __init__(self, settings: dict[str, Any] | None) -> None:
        settings = settings or {}
        folder = weights_folder(settings)
        loading.offline()
        try:
            module = importlib.import_module(PIPELINE_MODULE)
        except ImportError as exc:
            raise ConfigError(
                KEY, f"needs wilor-mini (pip install git+https://github.com/warmshao/WiLoR-mini): {exc}"
            ) from None
        device = loading.resolve_device(settings.get("device", "auto"), KEY)
        dtype = loading.resolve_dtype(settings.get("dtype", "auto"), device, KEY, "float16")
        # WiLoR-mini's defaults as params.yaml gives them (the schema requires each).
        self.confidence = float(settings["detection_confidence"])
        self.rescale_factor = float(settings["rescale_factor"])
        self.pipeline = module.WiLorHandPose3dEstimationPipeline(
            device=device, dtype=dtype, wilor_pretrained_dir=str(folder), verbose=False
        )

    def __call__(self, rgb: np.ndarray) -> list[Detection]:
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ShapeError("frame", "(H, W, 3) RGB", rgb.shape)
        result = self.pipeline.hand_detector(rgb, conf=self.confidence, verbose=False)[0]
        boxes = np.asarray(result.boxes.data.cpu().numpy(), dtype=float).reshape(-1, 6)
        if not len(boxes):
            return []
        outputs = self.pipeline.predict_with_bboxes(rgb, boxes[:, :4], boxes[:, 5], rescale_factor=self.rescale_factor)
        return detections_from_wilor(boxes, outputs)


def make_estimator(settings: dict[str, Any] | None) -> WiLoRHands:
    """Entry point of ``ego2robot.hand_estimators``: ``wilor``."""
    return WiLoRHands(settings)
