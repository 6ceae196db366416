"""ProPainter removal (``inpaint.method: propainter``), App. A.4 Hand removal.

ProPainter has no installable package (the PyPI name ``propainter`` is an unrelated
wrapper), so this adapter imports the three networks from a local checkout of its
repository (github.com/sczhou/ProPainter) and runs the inference of its
``inference_propainter.py`` on one block of the inpaint stage:

1. bidirectional flow with RAFT (``model.modules.flow_comp_raft.RAFT_bi``) on short clips;
2. flow completion inside the fill region (``model.recurrent_flow_completion.RecurrentFlowCompleteNet``:
   ``forward_bidirect_flow`` then ``combine_flow``), in sub-videos of ``subvideo_length``;
3. image propagation along the completed flow (``InpaintGenerator.img_propagation``);
4. the transformer over windows of ``neighbor_length`` neighbours plus reference frames
   every ``ref_stride`` (``InpaintGenerator.__call__``), overlapping windows averaged.

Only the fill region's pixels are taken from the result; the rest of each frame is the
input, bit for bit. Frames are padded to a multiple of 8 (ProPainter's stride) and cropped
back. Settings (``inpaint.settings.propainter``): ``repo`` (the checkout), ``weights`` (the
folder holding ``raft-things.pth``, ``recurrent_flow_completion.pth``, ``ProPainter.pth``),
``device`` (auto/cpu/cuda), ``fp16`` (GPU only), and the A.4 settings ``neighbor_length``,
``ref_stride``, ``subvideo_length``, ``raft_iter``. docs/visual.md says how to set one up.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.errors import ConfigError, ShapeError
from ego2robot.models import loading

KEY = "inpaint.settings.propainter"
WEIGHTS = ("raft-things.pth", "recurrent_flow_completion.pth", "ProPainter.pth")
MODULES = ("model.modules.flow_comp_raft", "model.recurrent_flow_completion", "model.propainter")
STRIDE = 8  # ProPainter's encoder downsamples by 8: frame sizes must be multiples of it


def short_clip_length(width: int) -> int:
    """Frames per RAFT call by frame width, as ProPainter's inference chooses them (memory)."""
    return 12 if width <= 640 else 8 if width <= 720 else 4 if width <= 1280 else 2


def reference_frames(t: int, neighbours: list[int], length: int, ref_stride: int, ref_num: int) -> list[int]:
    """Non-local reference frames for the window around ``t``: every ``ref_stride``-th
    frame not among ``neighbours``, all of the video when ``ref_num`` is −1, else the
    first ``ref_num`` of them in [t − ref_stride·⌊ref_num/2⌋, t + ref_stride·⌊ref_num/2⌋)."""
    if ref_num == -1:
        return [i for i in range(0, length, ref_stride) if i not in neighbours]
    start = max(0, t - ref_stride * (ref_num // 2))
    end = min(length, t + ref_stride * (ref_num // 2))
    refs = [i for i in range(start, end, ref_stride) if i not in neighbours]
    return refs[:ref_num]


def subvideos(length: int, step: int, pad: int) -> Iterator[tuple[int, int, int, int]]:
    """ProPainter's sub-videos: windows [s, e) of ``step`` frames grown by ``pad`` either side
    (context), and [keep0, keep1), the part of a window's result that is its own."""
    for f in range(0, length, step):
        s, e = max(0, f - pad), min(length, f + step + pad)
        yield s, e, f - s, min(length, f + step) - s


class ProPainterInpainter:
    """``inpaint(frames (T, H, W, 3) uint8, regions (T, H, W) bool) → (T, H, W, 3) uint8``."""

    def __init__(self, settings: dict[str, Any]) -> None:
        import torch

        self.torch = torch
        repo = _folder(settings, "repo")
        weights = _folder(settings, "weights")
        for name in WEIGHTS:
            if not (weights / name).is_file():
                raise ConfigError(f"{KEY}.weights", f"{weights} has no {name} (ProPainter's three checkpoints)")
        raft, flow, painter = _import_checkout(repo)
        self.device = loading.resolve_device(str(settings.get("device", "auto")), KEY)
        # The A.4 settings as params.yaml gives them (the schema requires each).
        self.half = bool(settings["fp16"]) and self.device.type == "cuda"
        self.neighbor_length = int(settings["neighbor_length"])
        self.ref_stride = int(settings["ref_stride"])
        self.subvideo_length = int(settings["subvideo_length"])
        self.raft_iter = int(settings["raft_iter"])
        self.raft = raft.RAFT_bi(str(weights / "raft-things.pth"), self.device)
        self.flow_complete = flow.RecurrentFlowCompleteNet(str(weights / "recurrent_flow_completion.pth"))
        self.flow_complete.to(self.device).eval()
        self.generator = painter.InpaintGenerator(model_path=str(weights / "ProPainter.pth")).to(self.device).eval()
        if self.half:
            self.flow_complete, self.generator = self.flow_complete.half(), self.generator.half()

    def __call__(self, frames: np.ndarray, regions: np.ndarray) -> np.ndarray:
        frames, regions = np.asarray(frames), np.asarray(regions, bool)
        if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
            raise ShapeError("frames", "(T, H, W, 3) uint8", frames.shape)
        if regions.shape != frames.shape[:3]:
            raise ShapeError("regions", str(frames.shape[:3]), regions.shape)
        if not regions.any():
            return frames.copy()
        torch = self.torch
        T, H, W = regions.shape
        ph, pw = -H % STRIDE, -W % STRIDE
        padded = np.pad(frames, ((0, 0), (0, ph), (0, pw), (0, 0)), mode="edge")
        mask = np.pad(regions, ((0, 0), (0, ph), (0, pw)))
        with torch.no_grad():
            video = torch.from_numpy(padded).permute(0, 3, 1, 2)[None].float().div(127.5).sub(1.0).to(self.device)
            masks = torch.from_numpy(mask)[None, :, None].float().to(self.device)
            flows = self._flows(video)
            if self.half:
                video, masks, flows = video.half(), masks.half(), (flows[0].half(), flows[1].half())
            flows = self._complete_flows(flows, masks)
            updated, updated_masks = self._propagate(video, flows, masks)
            filled = self._transformer(updated, flows, masks, updated_masks, padded)
        out = frames.copy()
        out[regions] = filled[:, :H, :W][regions]
        return out

    def _flows(self, video: Any) -> tuple[Any, Any]:
        torch, length = self.torch, video.shape[1]
        clip = short_clip_length(video.shape[-1])
        forward, backward = [], []
        for f in range(0, length, clip):
            end = min(length, f + clip)
            flows_f, flows_b = self.raft(video[:, max(f - 1, 0) : end], iters=self.raft_iter)
            forward.append(flows_f)
            backward.append(flows_b)
        return torch.cat(forward, dim=1), torch.cat(backward, dim=1)

    def _complete_flows(self, flows: tuple[Any, Any], masks: Any) -> tuple[Any, Any]:
        torch, length, pad = self.torch, flows[0].shape[1], 5
        forward, backward = [], []
        for s, e, keep0, keep1 in subvideos(length, self.subvideo_length, pad):
            piece = (flows[0][:, s:e], flows[1][:, s:e])
            predicted, _ = self.flow_complete.forward_bidirect_flow(piece, masks[:, s : e + 1])
            combined = self.flow_complete.combine_flow(piece, predicted, masks[:, s : e + 1])
            forward.append(combined[0][:, keep0:keep1])
            backward.append(combined[1][:, keep0:keep1])
        return torch.cat(forward, dim=1), torch.cat(backward, dim=1)

    def _propagate(self, video: Any, flows: tuple[Any, Any], masks: Any) -> tuple[Any, Any]:
        torch, length, pad = self.torch, video.shape[1], 10
        step = min(100, self.subvideo_length)
        h, w = video.shape[-2:]
        frames_out, masks_out = [], []
        for s, e, keep0, keep1 in subvideos(length, step, pad):
            piece_masks = masks[:, s:e]
            images, local = self.generator.img_propagation(
                video[:, s:e] * (1 - piece_masks),
                (flows[0][:, s : e - 1], flows[1][:, s : e - 1]),
                piece_masks,
                "nearest",
            )
            t = e - s
            updated = video[:, s:e] * (1 - piece_masks) + images.view(1, t, 3, h, w) * piece_masks
            frames_out.append(updated[:, keep0:keep1])
            masks_out.append(local.view(1, t, 1, h, w)[:, keep0:keep1])
        return torch.cat(frames_out, dim=1), torch.cat(masks_out, dim=1)

    def _transformer(
        self, updated: Any, flows: tuple[Any, Any], masks: Any, updated_masks: Any, padded: np.ndarray
    ) -> np.ndarray:
        length, (h, w) = updated.shape[1], updated.shape[-2:]
        stride = max(self.neighbor_length // 2, 1)
        ref_num = self.subvideo_length // self.ref_stride if length > self.subvideo_length else -1
        total = np.zeros(padded.shape, np.float64)
        count = np.zeros(padded.shape[0], np.int32)
        region = masks[0, :, 0].cpu().numpy() > 0.5
        for f in range(0, length, stride):
            neighbours = list(range(max(0, f - stride), min(length, f + stride + 1)))
            ids = neighbours + reference_frames(f, neighbours, length, self.ref_stride, ref_num)
            window_flows = (flows[0][:, neighbours[:-1]], flows[1][:, neighbours[:-1]])
            predicted = self.generator(
                updated[:, ids], window_flows, masks[:, ids], updated_masks[:, ids], len(neighbours)
            )
            images = ((predicted.view(-1, 3, h, w).float() + 1) / 2).clamp(0, 1).cpu().permute(0, 2, 3, 1).numpy() * 255
            for k, t in enumerate(neighbours):
                total[t] += np.where(region[t][..., None], images[k], padded[t])
                count[t] += 1
        return np.clip(np.round(total / np.maximum(count, 1)[:, None, None, None]), 0, 255).astype(np.uint8)


def _folder(settings: dict[str, Any], name: str) -> Path:
    value = settings.get(name)
    if not value:
        raise ConfigError(
            f"{KEY}.{name}", "not set (a local ProPainter checkout and its weights folder; docs/visual.md)"
        )
    folder = Path(str(value)).expanduser()
    if not folder.is_dir():
        raise ConfigError(f"{KEY}.{name}", f"folder not found: {folder}")
    return folder


def _import_checkout(repo: Path) -> tuple[Any, Any, Any]:
    """The checkout's three network modules, imported with ``repo`` first on the path."""
    for module in MODULES:
        if not (repo / (module.replace(".", "/") + ".py")).is_file():
            raise ConfigError(f"{KEY}.repo", f"{repo} is not a ProPainter checkout (no {module.replace('.', '/')}.py)")
    if str(repo) not in sys.path:
        sys.path.insert(0, str(repo))
    try:
        return tuple(importlib.import_module(module) for module in MODULES)  # type: ignore[return-value]
    except Exception as exc:  # its own imports (e.g. a missing dependency of the checkout)
        raise ConfigError(
            f"{KEY}.repo", f"importing ProPainter from {repo} failed: {type(exc).__name__}: {exc}"
        ) from None


def make_inpainter(settings: dict[str, Any]) -> ProPainterInpainter:
    """Entry point ``ego2robot.inpainters: propainter``."""
    return ProPainterInpainter(settings)
