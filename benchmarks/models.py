"""Per-frame cost of the model plug-ins beside the CPU built-in, on whatever device is here.

Times, per frame, on the same frames at 640 × 480 and 1920 × 1080 (``--sizes``):

- ``sam3``: the SAM 3 video plug-in (text prompt "person", one chunk, anchor in the middle);
- ``depth``: the Depth Anything plug-in;
- ``builtin_masks``: the built-in segmenter on the same frames with their hand keypoints.

The frames are a synthetic episode (``sources.synthetic`` of ``params.yaml``) resized to each
size, its keypoints' intrinsics scaled with it. Without ``--sam3-checkpoint`` /
``--depth-checkpoint`` the plug-ins load randomly initialised full-size architectures
(SAM 3 as ``Sam3VideoConfig()`` defines it; Depth Anything V2 Small) saved to a temporary
folder: the cost of a forward pass does not depend on the weights. The random detector
finds no objects, so SAM 3's tracker cost is left out there; give a checkpoint to include
it. Last line (medians over sizes):

    models sam3_ms_per_frame=<x> depth_ms_per_frame=<y> builtin_masks_ms_per_frame=<z> device=<name>

    python benchmarks/models.py [--frames 4] [--sizes 640x480 1920x1080] [--device auto]
        [--sam3-checkpoint DIR] [--depth-checkpoint DIR] [--skip sam3 depth builtin]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from ego2robot import config
from ego2robot.sources import synthetic

PARAMS = config.load_params()
PROMPT = PARAMS["masks"]["text_prompt"]


def full_size_sam3(folder: Path) -> Path:
    """``Sam3VideoConfig()``'s architecture, random weights, and a processor at its 1008 px."""
    from transformers import (
        Sam2VideoVideoProcessor,
        Sam3ImageProcessor,
        Sam3VideoConfig,
        Sam3VideoModel,
        Sam3VideoProcessor,
    )

    from ego2robot.evaluation.offline_models import clip_tokenizer

    Sam3VideoModel(Sam3VideoConfig()).save_pretrained(folder)
    Sam3VideoProcessor(
        image_processor=Sam3ImageProcessor(),
        video_processor=Sam2VideoVideoProcessor(size={"height": 1008, "width": 1008}),
        tokenizer=clip_tokenizer(folder / "tokenizer_files"),
    ).save_pretrained(folder)
    return folder


def full_size_depth_anything(folder: Path) -> Path:
    """Depth Anything V2 Small's architecture (DINOv2-S backbone, DPT head), random weights,
    and its processor (518 px, multiple of 14, aspect kept)."""
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config, DPTImageProcessorPil

    backbone = Dinov2Config(
        hidden_size=384,
        num_hidden_layers=12,
        num_attention_heads=6,
        intermediate_size=1536,
        patch_size=14,
        image_size=518,
        out_indices=[3, 6, 9, 12],
        reshape_hidden_states=False,
    )
    config = DepthAnythingConfig(
        backbone_config=backbone,
        reassemble_hidden_size=384,
        neck_hidden_sizes=[48, 96, 192, 384],
        fusion_hidden_size=64,
        head_hidden_size=32,
        patch_size=14,
    )
    DepthAnythingForDepthEstimation(config).save_pretrained(folder)
    DPTImageProcessorPil(
        size={"height": 518, "width": 518},
        keep_aspect_ratio=True,
        ensure_multiple_of=14,
        do_pad=False,
        image_mean=[0.485, 0.456, 0.406],
        image_std=[0.229, 0.224, 0.225],
    ).save_pretrained(folder)
    return folder


def episode_at(size: tuple[int, int], frames: int) -> tuple[np.ndarray, dict, np.ndarray]:
    """``frames`` frames of synthetic right-000 resized to ``size`` (W, H), its keypoints,
    and its intrinsics scaled to that size."""
    cfg = {**PARAMS["sources"]["synthetic"], "duration_s": max(frames / PARAMS["sources"]["synthetic"]["fps"], 0.5)}
    ep = synthetic.generate(cfg, "synthetic", "right-000")
    rgb = ep.rendered.rgb[:frames]
    sx, sy = size[0] / rgb.shape[2], size[1] / rgb.shape[1]
    K = np.asarray(ep.meta.K, float) * np.array([[sx], [sy], [1.0]])
    resized = np.stack([cv2.resize(f, size, interpolation=cv2.INTER_LINEAR) for f in rgb])
    return resized, {side: kp[:frames] for side, kp in ep.keypoints_cam.items()}, K


def time_per_frame(run, frames: int) -> float:
    """Milliseconds per frame of ``run()`` (one warm-up call first, not timed)."""
    run()
    start = time.perf_counter()
    run()
    return 1000 * (time.perf_counter() - start) / frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=4)
    parser.add_argument("--sizes", nargs="+", default=["640x480", "1920x1080"])
    parser.add_argument("--device", default="auto")
    parser.add_argument("--sam3-checkpoint", type=Path, default=None)
    parser.add_argument("--depth-checkpoint", type=Path, default=None)
    parser.add_argument("--skip", nargs="*", default=[], choices=["sam3", "depth", "builtin"])
    args = parser.parse_args()

    import torch

    from ego2robot.models.depth_anything import make_depth_model
    from ego2robot.models.sam3_video import make_segmenter
    from ego2robot.visual.masks.segmenter import segment_arms

    device = (
        "cuda"
        if args.device == "auto" and torch.cuda.is_available()
        else ("cpu" if args.device == "auto" else args.device)
    )
    name = torch.cuda.get_device_name(0) if device == "cuda" else f"cpu ({torch.get_num_threads()} threads)"
    scratch = Path(tempfile.mkdtemp(prefix="e2r_models_"))
    segmenter = depth = None
    if "sam3" not in args.skip:
        folder = args.sam3_checkpoint or full_size_sam3(scratch / "sam3")
        segmenter = make_segmenter({"checkpoint": str(folder), "prompt": "text", "device": device})
    if "depth" not in args.skip:
        folder = args.depth_checkpoint or full_size_depth_anything(scratch / "depth")
        depth = make_depth_model({"checkpoint": str(folder), "device": device})
    builtin = PARAMS["masks"]["settings"]["builtin"]
    rows = {"sam3": [], "depth": [], "builtin_masks": []}
    for text in args.sizes:
        size = tuple(int(v) for v in text.lower().split("x"))
        frames, keypoints, K = episode_at(size, args.frames)
        valid = {side: np.ones(len(frames), bool) for side in keypoints}
        n = len(frames)
        row = {}
        if segmenter is not None:
            row["sam3"] = time_per_frame(lambda f=frames: segmenter(f, PROMPT, len(f) // 2), n)
        if depth is not None:
            row["depth"] = time_per_frame(lambda f=frames: [depth(frame) for frame in f], n)
        if "builtin" not in args.skip:
            row["builtin_masks"] = time_per_frame(
                lambda f=frames, kp=keypoints, ok=valid, k=K: segment_arms(f, kp, ok, k, builtin), n
            )
        for key, value in row.items():
            rows[key].append(value)
        print(f"{size[0]}x{size[1]}: " + " ".join(f"{k}_ms_per_frame={v:.1f}" for k, v in row.items()), flush=True)

    def median(key: str) -> str:
        return f"{np.median(rows[key]):.1f}" if rows[key] else "nan"

    print(
        f"models sam3_ms_per_frame={median('sam3')} depth_ms_per_frame={median('depth')} "
        f"builtin_masks_ms_per_frame={median('builtin_masks')} device={name.replace(' ', '_')}"
    )


if __name__ == "__main__":
    main()
