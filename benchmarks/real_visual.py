"""What is left of the person on real clips, without ground truth, and completion PSNR on real frames.

The real clips (default: both videos in ``../shared/data/``) carry no annotations, so they
go through Path B. A copy of the repository (``tests.helpers.copy_repo``) gets a ``video``
source (``my_videos``) whose folder holds symlinks to the clips, the synthetic source off,
``robots.use`` = ``--robots`` (default ``panda``), and runs ``snakemake all`` (hands,
segment, episodes, masks, inpaint, depth, render/composite, curation, export, report) with
``--keep-going``. Then, per clip, over the episodes its segment checkpoint lists
(``data/episodes/my_videos/<video>-<k>/``), from the files the workflow wrote: the episode
video ``rgb.mp4``, the masks (``masks.npz``), the inpainted video (``inpaint.npz``: its
region pixels put over the decoded ``rgb.mp4``, :meth:`ego2robot.io.visual.Inpainted.apply`)
and the composite ``data/robot/my_videos/<episode>/<morphology>/composite.mp4`` of the first
morphology:

- ``residual person_ratio``: the pixels MediaPipe's person segmenter
  (:class:`ego2robot.visual.person_prior.PersonPrior`, general model, P > 0.5) calls person
  in the inpainted video, over those it calls person in the episode video, each summed over
  all frames of the clip's episodes. 0 = the person is gone, 1 = nothing was removed. The
  segmenter is not a reference: it spills onto skin-coloured surfaces and misses sleeves
  (docs/visual.md), so the ratio is an indication, not an error rate. The column
  ``untouch`` is the part of it on pixels more than ``UNTOUCHED_MARGIN_PX`` from the frame's
  fill region, which removal left as they were: an arm the masks missed, or a surface
  (a red floor mat) the segmenter calls person in both videos; the rest is in or at the fill.
  The column ``spill`` is the share of the episode video's person pixels that lie in frames
  where the segmenter calls more than ``SPILL_FRAME_SHARE`` of the frame a person (on the
  kitchen clip: griddle, floor and wall in frames with no arm in view, docs/visual.md), and
  ``rest`` the ratio over the other frames: a diagnostic of the measure, printed beside it,
  not a replacement for it.
- ``residual inpainted_rate`` / ``composite_rate``: among the frames where MediaPipe's hand
  landmarker finds a hand in the episode video, the share where it still finds one in the
  inpainted (composite) frame near an original detection: a detection counts when the
  centroid of its 21 keypoints lies within 2 hand-widths of the centroid of one of the
  frame's original detections, the hand width being the larger side of the original
  detection's keypoint bounding box. The landmarker runs per frame
  (``static_image_mode=True``, palm detection on every frame, settings from
  ``hands.settings.builtin``), one fresh instance per video, so nothing is carried from the
  original into the processed video or from one frame's hand into the next; ``--tracking``
  uses the workflow's own estimator instead (:class:`MediaPipeHands`, tracking mode, also
  one fresh instance per video), which follows a faint leftover hand further.
- a contact sheet per clip, ``<out>/<video>.png``: ~6 evenly spaced frames with a hand,
  columns original / mask overlay (red) / inpainted / composite.

Completion (the standard video-inpainting protocol: real frames, the background known
because the mask is pasted on): per clip, a window of ``--window`` frames from the middle of
the clip at the working size (the source's ``max_side_px``, 640 by default), arm-shaped
masks pasted over it and filled, then compared with the real pixels. The shapes are the
ground-truth arm masks of a synthetic episode (``sources.synthetic`` as ``params.yaml``
ships it, ``--shapes-episode``), scaled uniformly to the frame's height, placed
bottom-centred and moved along a smooth random path (a sum of three sinusoids per axis,
seeded per clip: sideways up to ``--path-amplitude`` of the width either way, down up to
that share of the height, so the arm stays attached to the bottom edge), so that the background under a mask shows in other frames as it does
behind a real moving arm. The workflow's fill
(:func:`ego2robot.visual.stage.inpaint_frames` with ``params.yaml``'s ``inpaint``) and the
baseline ``cv2.inpaint`` (Telea, :func:`ego2robot.visual.removal.spatial.inpaint_spatial`) on the
same fill regions are compared inside the pasted mask, leaving out the pixels the person
segmenter calls person in the real frame (there the "known background" is the real arm,
which a fill should not reproduce). Per frame with at least 50 compared pixels: PSNR (peak
255) and SSIM (Gaussian 11 × 11 window, σ = 1.5, per RGB channel, computed on the mask's
bounding box and averaged over the compared pixels); median over frames and clips.

Published figures (``docs/visual.md``, YouTube-VOS at 432 × 240, ProPainter 34.43 dB / SSIM
0.9735, E2FGVI 33.71 dB) are over the whole frame, outside the mask included; the ``#``
line ``frame_psnr_median`` gives ours that way (the same error spread over the frame's
compared pixels) for that comparison only.

The last three lines:

    residual person_ratio=<x>
    residual inpainted_rate=<x> composite_rate=<y>
    completion psnr_median=<x> ssim_median=<y> baseline_psnr_median=<z>

    python benchmarks/real_visual.py [--videos A.mp4 B.mp4] [--max-duration-s 6] [--robots panda]
        [--cores 2] [--keep DIR | --workdir DIR] [--completion-only | --skip-completion]
        [--set masks.segmenter=sam3 --set inpaint.method=propainter ...]

``--set KEY=VALUE`` changes a ``params.yaml`` key both in the workflow's copy and for the
completion fill, so that the plug-ins (SAM 3, ProPainter: weights from a local folder named in
their settings) are measured by the same protocol as the built-ins. With ``--workdir`` the
finished run is measured as it was made; only the completion takes the overrides.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from ego2robot import config  # noqa: E402
from ego2robot.errors import ConfigError  # noqa: E402
from ego2robot.io import video  # noqa: E402
from ego2robot.io import visual as visual_io  # noqa: E402
from ego2robot.sources.common import safe_id  # noqa: E402
from ego2robot.visual.person_prior import PersonPrior, person_pixels  # noqa: E402

PARAMS = config.load_params()
SHARED_DATA = Path(os.environ.get("EGO2ROBOT_SHARED_DATA", REPO.parent / "shared" / "data"))
DEFAULT_VIDEOS = [SHARED_DATA / "ego_kitchen_grill.mp4", SHARED_DATA / "human_hand_video.mp4"]
SOURCE = "my_videos"  # the video source params.yaml ships (adapter: video), enabled in the copy
HAND_WIDTHS = 2.0  # a processed-frame hand this close (in hand widths) to an original one is "still there"
MIN_COMPARED_PX = 50  # completion: frames with fewer compared pixels are left out
SHEET_ROWS = 6
SPILL_FRAME_SHARE = 0.5  # a frame whose person pixels cover more than this share is "spill" (the ``spill`` column)
TILE_WIDTH = 320

Hand = np.ndarray  # (21, 2) image keypoints, pixels
Detector = Callable[[np.ndarray], list[Hand]]


# --------------------------------------------------------------------------- the workflow run


def parse_overrides(pairs: list[str]) -> dict:
    """``--set`` pairs (``masks.segmenter=sam3``: OmegaConf's dot-list syntax, values parsed
    as YAML) as one nested dict."""
    from omegaconf import OmegaConf

    return OmegaConf.to_container(OmegaConf.from_dotlist(pairs)) if pairs else {}


def with_overrides(params: dict, overrides: dict) -> dict:
    """``params`` with ``overrides`` merged in key by key, checked against the schema (a
    misspelt key is a :class:`~ego2robot.errors.ConfigError` naming it)."""
    from omegaconf import OmegaConf

    merged = OmegaConf.merge(OmegaConf.create(params), OmegaConf.create(overrides))
    return config.resolve(OmegaConf.to_container(merged, resolve=False))


def prepare_workdir(work: Path, videos: list[Path], max_duration_s: float | None, robots: list[str],
                    overrides: dict | None = None) -> Path:  # fmt: skip
    """A copy of the repository in ``work/repo`` with the clips as its only (video) source,
    and ``overrides`` (``--set``) merged into its ``params.yaml``."""
    from tests.helpers import copy_repo, set_params

    folder = work / "videos"
    folder.mkdir(parents=True)
    for path in videos:
        (folder / path.name).symlink_to(path.resolve())
    repo = copy_repo(work / "repo", shipped=True)
    head = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True
    ).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO, capture_output=True,
                           text=True).stdout.splitlines()  # fmt: skip
    print(
        f"# workflow: the working tree at {head} with {len(dirty)} uncommitted tracked files, copied to {repo}",
        flush=True,
    )
    set_params(repo, {"sources": {"synthetic": {"enabled": False},
                                  SOURCE: {"enabled": True, "path": str(folder), "max_duration_s": max_duration_s}},
                      "robots": {"use": robots}})  # fmt: skip
    if overrides:
        set_params(repo, overrides)
        print(f"# params.yaml overrides (--set): {json.dumps(overrides)}", flush=True)
    return repo


def run_workflow(repo: Path, cores: int) -> bool:
    """``snakemake all`` in ``repo`` (``--keep-going``); whether every job succeeded. A failure
    is reported with the tail of Snakemake's output, and the files that were written are
    still measured."""
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    env.setdefault("MUJOCO_GL", "egl")
    start = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "snakemake", "--cores", str(cores), "--keep-going",
                             "--workflow-profile", "workflow/profiles/default", "all"],
                            cwd=repo, env=env, capture_output=True, text=True)  # fmt: skip
    (repo / "logs").mkdir(exist_ok=True)
    (repo / "logs" / "real_visual_snakemake.log").write_text(result.stdout + result.stderr)
    print(
        f"# snakemake all: exit {result.returncode}, wall {time.perf_counter() - start:.0f} s on {cores} cores",
        flush=True,
    )
    if result.returncode != 0:
        print("# snakemake failed; the tail of its output:", flush=True)
        for line in (result.stdout + result.stderr).splitlines()[-40:]:
            print(f"#   {line}")
    return result.returncode == 0


def clip_episodes(repo: Path, clip: Path) -> tuple[str, list[Path]]:
    """(the clip's video id, its episode folders in order) from its segment checkpoint."""
    name = safe_id(clip.stem)
    segments_file = repo / "data" / "segments" / SOURCE / f"{name}.json"
    if not segments_file.is_file():
        return name, []
    segments = json.loads(segments_file.read_text())["segments"]
    folders = [repo / "data" / "episodes" / SOURCE / s["episode"] for s in segments]
    return name, [f for f in folders if (f / "episode.json").is_file()]


def first_morphology(repo: Path) -> str:
    """The first morphology the run in ``repo`` produced (its ``params.yaml``, read as it is:
    the schema here may have moved on since that run)."""
    import yaml

    return config.morphologies(yaml.safe_load((repo / "params.yaml").read_text()))[0]


# --------------------------------------------------------------------------- hands and person


class StaticHands:
    """MediaPipe's hand landmarker with palm detection on every frame (no tracking state):
    RGB frame → the (21, 2) pixel keypoints of each hand found."""

    def __init__(self, settings: dict | None) -> None:
        from mediapipe.python.solutions import hands as mp_hands

        from ego2robot.hands.mediapipe_estimator import MediaPipeSettings

        s = MediaPipeSettings.from_dict(settings)
        self._hands = mp_hands.Hands(static_image_mode=True, max_num_hands=s.max_hands, model_complexity=s.model_complexity,
                                     min_detection_confidence=s.min_detection_confidence)  # fmt: skip

    def __call__(self, rgb: np.ndarray) -> list[Hand]:
        height, width = rgb.shape[:2]
        result = self._hands.process(np.ascontiguousarray(rgb))
        return [
            np.array([[p.x * width, p.y * height] for p in hand.landmark]) for hand in result.multi_hand_landmarks or []
        ]

    def close(self) -> None:
        self._hands.close()


class TrackingHands:
    """The workflow's estimator (:class:`MediaPipeHands`, tracking mode), keypoints only."""

    def __init__(self, settings: dict | None) -> None:
        from ego2robot.hands.mediapipe_estimator import MediaPipeHands

        self._hands = MediaPipeHands(settings)

    def __call__(self, rgb: np.ndarray) -> list[Hand]:
        return [np.asarray(d.keypoints_2d) for d in self._hands(rgb)]

    def close(self) -> None:
        self._hands.close()


def hand_width(hand: Hand) -> float:
    """The larger side of the keypoints' bounding box, pixels."""
    return float(np.max(hand.max(axis=0) - hand.min(axis=0)))


def still_there(original: list[Hand], processed: list[Hand]) -> bool:
    """Whether a processed-frame hand's keypoint centroid lies within ``HAND_WIDTHS`` hand
    widths of an original hand's centroid."""
    for a in original:
        reach = HAND_WIDTHS * max(hand_width(a), 1.0)
        if any(np.linalg.norm(b.mean(axis=0) - a.mean(axis=0)) <= reach for b in processed):
            return True
    return False


@dataclass
class ClipResidual:
    """Counts over a clip's episodes."""

    person_original: int = 0
    person_inpainted: int = 0
    spill_original: int = 0  # of person_original, in frames where the segmenter calls > SPILL_FRAME_SHARE a person
    spill_inpainted: int = 0  # of person_inpainted, in the same frames
    untouched_inpainted: int = 0  # of those, away from the fill region (pixels the fill left as they were)
    hand_frames: int = 0  # frames with a hand in the original
    kept_inpainted: int = 0
    kept_composite: int = 0
    composite_frames: int = 0  # hand frames whose composite was measured
    frames: int = 0
    with_hand: list[tuple[Path, int]] = field(default_factory=list)  # (episode, frame) with a hand in the original
    every: list[tuple[Path, int]] = field(default_factory=list)  # (episode, frame), all of them

    def sheet(self) -> list[tuple[Path, int]]:
        """The contact sheet's frames: evenly spaced frames with a hand (any frames if none)."""
        return evenly_spaced(self.with_hand or self.every, SHEET_ROWS)

    @property
    def person_ratio(self) -> float:
        return self.person_inpainted / max(self.person_original, 1)

    @property
    def spill_share(self) -> float:
        """The share of the original's person pixels in the frames the segmenter mostly
        calls a person (more than ``SPILL_FRAME_SHARE`` of the frame)."""
        return self.spill_original / max(self.person_original, 1)

    @property
    def rest_ratio(self) -> float:
        """``person_ratio`` over the other frames."""
        return (self.person_inpainted - self.spill_inpainted) / max(self.person_original - self.spill_original, 1)

    @property
    def untouched_ratio(self) -> float:
        """The part of ``person_ratio`` on pixels more than ``UNTOUCHED_MARGIN_PX`` from the
        frame's fill region: what the segmenter calls person where removal changed nothing
        (an arm the masks missed, or a scene surface it calls person in both videos)."""
        return self.untouched_inpainted / max(self.person_original, 1)

    @property
    def inpainted_rate(self) -> float:
        return self.kept_inpainted / self.hand_frames if self.hand_frames else float("nan")

    @property
    def composite_rate(self) -> float:
        return self.kept_composite / self.composite_frames if self.composite_frames else float("nan")


def episode_videos(
    episode: Path, repo: Path, morphology: str
) -> tuple[Iterator[np.ndarray], Iterator[np.ndarray], Iterator[np.ndarray] | None]:
    """(original, inpainted, composite or None) frame iterators of one episode, decoded
    one frame at a time."""
    visual = repo / "data" / "visual" / SOURCE / episode.name
    inpainted = visual_io.read_inpainted(visual / "inpaint.npz")
    composite_file = repo / "data" / "robot" / SOURCE / episode.name / morphology / "composite.mp4"
    original = video.iter_frames(episode / "rgb.mp4")
    filled = (inpainted.apply(t, frame) for t, frame in enumerate(video.iter_frames(episode / "rgb.mp4")))
    composite = video.iter_frames(composite_file) if composite_file.is_file() else None
    return original, filled, composite


UNTOUCHED_MARGIN_PX = 15  # the segmenter's person blob spreads past a filled region's edge by about this much


def near_fill(region: np.ndarray) -> np.ndarray:
    """``region`` (H, W) bool grown by ``UNTOUCHED_MARGIN_PX``."""
    size = 2 * UNTOUCHED_MARGIN_PX + 1
    return cv2.dilate(region.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))) > 0


def measure_episode(episode: Path, repo: Path, morphology: str, tracking: bool, counts: ClipResidual) -> None:
    """Add one episode's person pixels and hand detections to ``counts``."""
    settings = PARAMS["hands"]["settings"].get("builtin")
    make: Callable[[], Detector] = (lambda: TrackingHands(settings)) if tracking else (lambda: StaticHands(settings))
    original, filled, composite = episode_videos(episode, repo, morphology)
    regions = visual_io.read_inpainted(repo / "data" / "visual" / SOURCE / episode.name / "inpaint.npz").region_masks
    detectors = [make(), make(), make()]  # one fresh landmarker per video
    with PersonPrior() as prior:
        for t, frame in enumerate(original):
            inpainted = next(filled)
            composed = next(composite, None) if composite is not None else None
            counts.frames += 1
            counts.every.append((episode, t))
            person = person_pixels(prior(frame))
            counts.person_original += int(person.sum())
            left = person_pixels(prior(inpainted))
            counts.person_inpainted += int(left.sum())
            if person.mean() > SPILL_FRAME_SHARE:
                counts.spill_original += int(person.sum())
                counts.spill_inpainted += int(left.sum())
            counts.untouched_inpainted += int((left & ~near_fill(regions[t])).sum())
            hands = detectors[0](frame)
            if not hands:
                continue
            counts.hand_frames += 1
            counts.with_hand.append((episode, t))
            counts.kept_inpainted += still_there(hands, detectors[1](inpainted))
            if composed is not None:
                counts.composite_frames += 1
                counts.kept_composite += still_there(hands, detectors[2](composed))
    for detector in detectors:
        detector.close()


# --------------------------------------------------------------------------- contact sheet


def tile(image: np.ndarray, label: str) -> np.ndarray:
    """``image`` scaled to ``TILE_WIDTH`` wide with ``label`` in its corner."""
    height = round(image.shape[0] * TILE_WIDTH / image.shape[1])
    out = cv2.resize(image, (TILE_WIDTH, height), interpolation=cv2.INTER_AREA)
    # a dark box, not a thick dark copy of the text: Hershey glyphs advance by their
    # thickness, so a 3 px outline drifts off a 1 px label letter by letter
    (width, text_height), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
    cv2.rectangle(out, (2, 2), (10 + width, 10 + text_height), (0, 0, 0), -1)
    cv2.putText(out, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def overlay(frame: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The frame with the mask tinted red and outlined."""
    out = frame.copy()
    out[mask] = (0.5 * out[mask] + 0.5 * np.array([255, 0, 0])).astype(np.uint8)
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(out, contours, -1, (255, 0, 0), 1)
    return out


def contact_sheet(picks: list[tuple[Path, int]], repo: Path, morphology: str, path: Path) -> None:
    """Rows = ``picks`` (episode, frame); columns original / masks / inpainted / composite."""
    rows = []
    for episode, t in picks:
        (frame,) = video.iter_frames_at(episode / "rgb.mp4", [t])
        visual = repo / "data" / "visual" / SOURCE / episode.name
        mask = visual_io.open_masks(visual / "masks.npz")[t]
        filled = visual_io.read_inpainted(visual / "inpaint.npz").apply(t, frame)
        composite_file = repo / "data" / "robot" / SOURCE / episode.name / morphology / "composite.mp4"
        composed = (
            next(iter(video.iter_frames_at(composite_file, [t]))) if composite_file.is_file() else np.zeros_like(frame)
        )
        name = f"{episode.name} t={t}"
        rows.append(np.hstack([tile(frame, name), tile(overlay(frame, mask), "masks"), tile(filled, "inpainted"),
                               tile(composed, morphology if composite_file.is_file() else "no composite")]))  # fmt: skip
    if rows:
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), cv2.cvtColor(np.vstack(rows), cv2.COLOR_RGB2BGR))


def evenly_spaced(items: list, k: int) -> list:
    if len(items) <= k:
        return list(items)
    return [items[i] for i in np.linspace(0, len(items) - 1, k).round().astype(int)]


def residuals(repo: Path, clips: list[Path], tracking: bool, out: Path) -> None:
    """The residual figures of every clip, and its contact sheet."""
    morphology = first_morphology(repo)
    ratios, rest_ratios, inpainted_rates, composite_rates = [], [], [], []
    print(f"{'clip':<22} {'episodes':>8} {'frames':>6} {'hand fr':>7} {'person':>7} {'untouch':>7} {'spill':>6}"
          f" {'rest':>6} {'inpaint':>7} {'compos':>7} {'s':>5}")  # fmt: skip
    for clip in clips:
        name, episodes = clip_episodes(repo, clip)
        if not episodes:
            print(f"{name:<22} no episode (see data/segments/{SOURCE}/{name}.json and logs/)")
            continue
        start = time.perf_counter()
        counts = ClipResidual()
        for episode in episodes:
            measure_episode(episode, repo, morphology, tracking, counts)
        contact_sheet(counts.sheet(), repo, morphology, out / f"{name}.png")
        ratios.append(counts.person_ratio)
        rest_ratios.append(counts.rest_ratio)
        if counts.hand_frames:  # a clip where the landmarker never finds a hand says nothing here
            inpainted_rates.append(counts.inpainted_rate)
        if counts.composite_frames:
            composite_rates.append(counts.composite_rate)
        print(f"{name:<22} {len(episodes):>8} {counts.frames:>6} {counts.hand_frames:>7} {counts.person_ratio:>7.3f}"
              f" {counts.untouched_ratio:>7.3f} {counts.spill_share:>6.3f} {counts.rest_ratio:>6.3f} {counts.inpainted_rate:>7.3f} {counts.composite_rate:>7.3f} {time.perf_counter() - start:>5.0f}",
              flush=True)  # fmt: skip
    print(
        "# untouch: the part of person on pixels more than"
        f" {UNTOUCHED_MARGIN_PX} px from the fill region (a missed arm, or a surface called person in both videos)"
    )
    print(f"# spill: share of the original's person pixels in frames the segmenter calls more than {SPILL_FRAME_SHARE:.0%}"
          f" a person; rest: person over the other frames; rest median={median(rest_ratios):.3f}")  # fmt: skip
    print(f"# contact sheets: {out}/<clip>.png; composites of {morphology}; hand rates over the {len(inpainted_rates)}"
          " clips where the landmarker found a hand in the original")  # fmt: skip
    print(f"residual person_ratio={median(ratios):.3f}")
    print(f"residual inpainted_rate={median(inpainted_rates):.3f} composite_rate={median(composite_rates):.3f}")


def median(values: list[float]) -> float:
    return float(np.median(values)) if values else float("nan")


# --------------------------------------------------------------------------- completion


def window(clip: Path, length: int) -> np.ndarray:
    """``length`` frames from the middle of ``clip`` at the workflow's working size (the video
    source's ``max_side_px``); the last ``length`` decoded when the header overstates it."""
    from ego2robot.sources.video import open_video

    cfg = {**PARAMS["sources"][SOURCE], "max_duration_s": None}
    source = open_video(cfg, clip, PARAMS["hands"]["default_fovy_deg"])
    start = max(0, video.video_info(clip).num_frames // 2 - length // 2)
    kept: deque[np.ndarray] = deque(maxlen=length)
    for t, frame in enumerate(source.frames()):
        kept.append(frame)
        if t + 1 >= start + length:
            break
    return np.stack(kept)


def arm_shapes(episode: str) -> np.ndarray:
    """(T, h, w) bool ground-truth arm masks of a synthetic episode (frames with an arm)."""
    from ego2robot.sources import synthetic

    masks = synthetic.generate(PARAMS["sources"]["synthetic"], "synthetic", episode).rendered.arm_mask
    return masks[masks.reshape(len(masks), -1).any(axis=1)]


def smooth_path(length: int, rng: np.random.Generator) -> np.ndarray:
    """(length, 2) offsets in [−1, 1], each axis a normalised sum of three sinusoids of
    0.5–2 cycles over the window with random phases and weights."""
    t = np.arange(length)[:, None] / max(length, 1)
    path = np.zeros((length, 2))
    for axis in range(2):
        cycles, phases, weights = rng.uniform(0.5, 2.0, 3), rng.uniform(0, 2 * np.pi, 3), rng.uniform(0.3, 1.0, 3)
        path[:, axis] = (weights * np.sin(2 * np.pi * cycles * t + phases)).sum(axis=1) / weights.sum()
    return path


def fitted_shape(shape: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A (h, w) mask scaled uniformly to the frame's height (or width, whichever fits) and
    placed bottom-centred in a (H, W) frame, so that an arm entering from the bottom still does."""
    width, height = size
    scale = min(width / shape.shape[1], height / shape.shape[0])
    w, h = round(shape.shape[1] * scale), round(shape.shape[0] * scale)
    out = np.zeros((height, width), np.uint8)
    x0 = (width - w) // 2
    out[height - h :, x0 : x0 + w] = cv2.resize(shape.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST)
    return out


def pasted_masks(shapes: np.ndarray, size: tuple[int, int], length: int, seed: int, amplitude: float) -> np.ndarray:
    """(length, H, W) bool: the shapes (played forward and back) fitted to ``size`` =
    (width, height) and shifted along a smooth random path: sideways by up to ``amplitude``
    of the width either way, down by up to ``amplitude`` of the height (never up, so that an
    arm entering from the bottom edge stays attached to it)."""
    width, height = size
    order = np.arange(length) % max(2 * len(shapes) - 2, 1)
    order = np.where(order < len(shapes), order, 2 * len(shapes) - 2 - order)
    path = smooth_path(length, np.random.default_rng(seed))
    dx, dy = amplitude * width * path[:, 0], amplitude * height * (path[:, 1] + 1) / 2
    out = np.zeros((length, height, width), bool)
    for t, s in enumerate(order):
        shift = np.float32([[1, 0, dx[t]], [0, 1, dy[t]]])
        out[t] = cv2.warpAffine(fitted_shape(shapes[s], size), shift, (width, height), flags=cv2.INTER_NEAREST) > 0
    return out


def ssim_on(a: np.ndarray, b: np.ndarray, where: np.ndarray) -> float:
    """Mean SSIM (Wang et al. 2004: Gaussian 11 × 11, σ = 1.5, K = 0.01, 0.03, L = 255) over
    the RGB channels and the pixels of ``where``, computed on its bounding box (padded by
    the window's radius)."""
    v, u = np.nonzero(where)
    pad = 5
    y0, y1 = max(v.min() - pad, 0), min(v.max() + pad + 1, where.shape[0])
    x0, x1 = max(u.min() - pad, 0), min(u.max() + pad + 1, where.shape[1])
    x, y = a[y0:y1, x0:x1].astype(np.float64), b[y0:y1, x0:x1].astype(np.float64)
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2

    def blur(image: np.ndarray) -> np.ndarray:
        return cv2.GaussianBlur(image, (11, 11), 1.5, borderType=cv2.BORDER_REFLECT)

    mx, my = blur(x), blur(y)
    sxx, syy, sxy = blur(x * x) - mx * mx, blur(y * y) - my * my, blur(x * y) - mx * my
    ssim = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))
    return float(ssim[where[y0:y1, x0:x1]].mean())


def completion(clips: list[Path], length: int, shapes_episode: str, amplitude: float, seed: int) -> None:
    """Completion PSNR / SSIM of the workflow's fill and of ``cv2.inpaint`` on every clip."""
    from ego2robot.visual.metrics import psnr
    from ego2robot.visual.removal.spatial import inpaint_spatial
    from ego2robot.visual.stage import inpaint_frames

    start = time.perf_counter()
    shapes = arm_shapes(shapes_episode)
    print(
        f"# completion: {len(shapes)} arm shapes from synthetic {shapes_episode} in {time.perf_counter() - start:.0f} s",
        flush=True,
    )
    radius = int((PARAMS["inpaint"].get("settings") or {}).get("builtin", {}).get("spatial_radius_px", 5))
    totals: dict[str, list[float]] = {
        "psnr": [],
        "ssim": [],
        "baseline": [],
        "baseline_ssim": [],
        "frame": [],
        "baseline_frame": [],
    }
    print(f"{'clip':<22} {'frames':>6} {'size':>8} {'mask%':>6} {'person%':>7} {'PSNR':>6} {'SSIM':>6}"
          f" {'cv2':>6} {'cv2SSIM':>7} {'framePSNR':>9} {'s':>5}")  # fmt: skip
    for index, clip in enumerate(clips):
        start = time.perf_counter()
        frames = window(clip, length)
        height, width = frames.shape[1:3]
        masks = pasted_masks(shapes, (width, height), len(frames), seed + index, amplitude)
        with PersonPrior() as prior:
            person = np.stack([person_pixels(prior(f)) for f in frames])
        filled, regions = inpaint_frames(frames, masks, PARAMS["inpaint"])
        out: dict[str, list[float]] = {k: [] for k in totals}
        excluded = 0
        for t in range(len(frames)):
            compared = masks[t] & ~person[t]
            excluded += int((masks[t] & person[t]).sum())
            if compared.sum() < MIN_COMPARED_PX:
                continue
            baseline = inpaint_spatial(frames[t], regions[t], radius)
            share = compared.sum() / (~person[t]).sum()  # the same error over the frame's compared pixels
            for key, fill in (("", filled[t]), ("baseline", baseline)):
                value = psnr(fill, frames[t], compared)
                out[key or "psnr"].append(value)
                out[f"{key}_ssim" if key else "ssim"].append(ssim_on(fill, frames[t], compared))
                out[f"{key}_frame" if key else "frame"].append(value - 10 * np.log10(share))
        for key, values in out.items():
            totals[key].extend(values)
        print(f"{safe_id(clip.stem):<22} {len(out['psnr']):>6} {width:>4}x{height:<3} {100 * masks.mean():>6.1f}"
              f" {100 * excluded / max(masks.sum(), 1):>7.1f} {median(out['psnr']):>6.2f} {median(out['ssim']):>6.3f}"
              f" {median(out['baseline']):>6.2f} {median(out['baseline_ssim']):>7.3f} {median(out['frame']):>9.2f}"
              f" {time.perf_counter() - start:>5.0f}", flush=True)  # fmt: skip
    print(f"# completion frame_psnr_median={median(totals['frame']):.2f} baseline_frame_psnr_median="
          f"{median(totals['baseline_frame']):.2f} baseline_ssim_median={median(totals['baseline_ssim']):.3f}"
          " (whole-frame PSNR, as ProPainter 34.43 / E2FGVI 33.71 on YouTube-VOS)")  # fmt: skip
    print(
        f"completion psnr_median={median(totals['psnr']):.2f} ssim_median={median(totals['ssim']):.3f}"
        f" baseline_psnr_median={median(totals['baseline']):.2f}"
    )


# --------------------------------------------------------------------------- main


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--videos", nargs="+", type=Path, default=DEFAULT_VIDEOS, help="real clips (default: ../shared/data)"
    )
    parser.add_argument(
        "--max-duration-s", type=float, default=None, help="the source's max_duration_s (default: whole clips)"
    )
    parser.add_argument(
        "--robots", default="panda", help="comma-separated morphologies (the first one's composite is measured)"
    )
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--keep", type=Path, default=None, help="run the workflow in this (new) folder and keep it")
    parser.add_argument("--workdir", type=Path, default=None, help="measure an existing finished run (a --keep folder)")
    parser.add_argument(
        "--tracking", action="store_true", help="hand landmarker in tracking mode (the workflow's estimator)"
    )
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "out" / "real_visual", help="contact sheets")
    parser.add_argument("--completion-only", action="store_true", help="only the completion PSNR (no Snakemake)")
    parser.add_argument("--skip-completion", action="store_true")
    parser.add_argument("--window", type=int, default=120, help="completion: frames per clip")
    parser.add_argument(
        "--shapes-episode", default="right-000", help="completion: synthetic episode whose arm masks are pasted"
    )
    parser.add_argument(
        "--path-amplitude", type=float, default=0.2, help="completion: path extent, fraction of the frame"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="a params.yaml key for the workflow run and the completion fill, e.g. masks.segmenter=sam3 "
        "(repeatable; a plug-in's weights come from its settings' local folder)",
    )  # fmt: skip
    args = parser.parse_args()
    global PARAMS
    overrides = parse_overrides(args.overrides)
    try:
        PARAMS = with_overrides(PARAMS, overrides)
    except (ConfigError, ValueError) as error:
        raise SystemExit(f"--set: {error}") from None
    clips = [p.resolve() for p in args.videos]
    missing = [str(p) for p in clips if not p.is_file()]
    if missing:
        raise SystemExit(f"no such video: {', '.join(missing)}")
    if not args.completion_only:
        if args.workdir is not None:
            repo = args.workdir / "repo"
            print(f"# measuring the finished run in {repo}")
            residuals(repo, clips, args.tracking, args.out)
        else:
            work = Path(tempfile.mkdtemp(prefix="real_visual-") if args.keep is None else args.keep)
            try:
                repo = prepare_workdir(work, clips, args.max_duration_s, args.robots.split(","), overrides)
                run_workflow(repo, args.cores)
                residuals(repo, clips, args.tracking, args.out)
            finally:
                if args.keep is None:
                    shutil.rmtree(work, ignore_errors=True)
    if not args.skip_completion:
        completion(clips, args.window, args.shapes_episode, args.path_amplitude, args.seed)


if __name__ == "__main__":
    main()
