"""Figures of Snakemake's report (``snakemake --report report.html``), per (source, morphology).

- :func:`contact_sheet`: rows of sampled frames — original, person mask over it, inpainted,
  composited robot — of an episode.
- :func:`trajectory_figure`: the gripper TCP position (world) and opening over time, per hand.
- :func:`base_figure`: the searched robot bases seen from above with the trajectories they
  serve, labelled with their reachable fraction.
- :func:`curation_figure`: frames removed per reason and episodes kept/removed.

Figures are RGB arrays (uint8); :func:`save_png` writes one atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ego2robot.io.atomic import atomic_file


def _label(image: np.ndarray, text: str) -> np.ndarray:
    out = image.copy()
    cv2.rectangle(out, (0, 0), (out.shape[1], 16), (0, 0, 0), -1)
    cv2.putText(out, text, (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def mask_overlay(rgb: np.ndarray, mask: np.ndarray, colour=(255, 60, 60), alpha: float = 0.5) -> np.ndarray:
    """``rgb`` with ``mask`` tinted in ``colour``."""
    out = rgb.astype(np.float32)
    out[mask] = (1 - alpha) * out[mask] + alpha * np.asarray(colour, np.float32)
    return out.astype(np.uint8)


def contact_sheet(
    original: list[np.ndarray],
    masks: list[np.ndarray],
    inpainted: list[np.ndarray],
    composite: list[np.ndarray],
    frame_ids: list[int],
) -> np.ndarray:
    """One row per sampled frame: original | mask | inpainted | composite."""
    rows = []
    for o, m, i, c, t in zip(original, masks, inpainted, composite, frame_ids):
        rows.append(
            np.concatenate(
                [
                    _label(o, f"frame {t}"),
                    _label(mask_overlay(o, m), "person mask"),
                    _label(i, "inpainted"),
                    _label(c, "composite"),
                ],
                axis=1,
            )
        )
    return np.concatenate(rows, axis=0)


def _figure_to_array(fig) -> np.ndarray:
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    import matplotlib.pyplot as plt

    plt.close(fig)
    return image


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def trajectory_figure(tracks: dict[str, dict[str, dict[str, np.ndarray]]], fps: dict[str, float]) -> np.ndarray:
    """``tracks[episode][hand]`` holds ``position`` (T, 3) and ``width`` (T,)."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for episode, hands in tracks.items():
        for hand, arrays in hands.items():
            t = np.arange(len(arrays["width"])) / fps[episode]
            for k, axis in enumerate("xyz"):
                axes[0].plot(t, arrays["position"][:, k], lw=1, label=f"{episode} {hand} {axis}")
            axes[1].plot(t, arrays["width"] * 1000, lw=1, label=f"{episode} {hand}")
    axes[0].set_ylabel("TCP position, world (m)")
    axes[1].set_ylabel("gripper opening (mm)")
    axes[1].set_xlabel("time (s)")
    axes[0].legend(fontsize=5, ncol=3)
    axes[1].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return _figure_to_array(fig)


def base_figure(bases: dict[str, dict[str, Any]], tracks: dict[str, dict[str, dict[str, np.ndarray]]]) -> np.ndarray:
    """Top view (world x, y) of each episode's bases and the TCP paths they serve."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 5))
    for k, (episode, base) in enumerate(bases.items()):
        colour = f"C{k % 10}"
        for hand, arm in base.get("arms", {}).items():
            if "position" not in arm:
                continue
            x, y = arm["position"][0], arm["position"][1]
            ax.plot(x, y, "s", color=colour, ms=8)
            ax.annotate(f"{episode} {hand} fr={arm.get('fr', float('nan')):.2f}", (x, y), fontsize=6)
            path = tracks.get(episode, {}).get(hand)
            if path is not None:
                ax.plot(path["position"][:, 0], path["position"][:, 1], "-", color=colour, lw=1)
    ax.set_xlabel("world x (m)")
    ax.set_ylabel("world y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("robot bases (squares) and TCP paths, seen from above")
    fig.tight_layout()
    return _figure_to_array(fig)


def curation_figure(report: dict[str, Any]) -> np.ndarray:
    """Bars of frames per removal reason, and the kept/removed episode counts in the title."""
    plt = _pyplot()
    reasons = report["frames"]["by_reason"]
    names = [n for n, c in reasons.items() if c > 0] or ["(none)"]
    counts = [reasons.get(n, 0) for n in names]
    fig, ax = plt.subplots(figsize=(7, 0.4 * len(names) + 1.5))
    ax.barh(names, counts, color="C3")
    ep, fr = report["episodes"], report["frames"]
    ax.set_title(f"kept {fr['kept']}/{fr['total']} frames, {ep['kept']}/{ep['total']} episodes")
    ax.set_xlabel("frames")
    fig.tight_layout()
    return _figure_to_array(fig)


def notice(text: str, size: tuple[int, int] = (120, 480)) -> np.ndarray:
    """A plain figure that only says ``text`` (for a dataset with nothing to draw)."""
    image = np.full((*size, 3), 245, np.uint8)
    cv2.putText(image, text, (12, size[0] // 2), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (60, 60, 60), 1, cv2.LINE_AA)
    return image


def save_png(path: str | Path, image: np.ndarray) -> None:
    """Write an RGB image as PNG, atomically."""
    ok, png = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError(f"could not encode {path} as PNG")
    with atomic_file(path) as tmp:
        Path(tmp).write_bytes(png.tobytes())
