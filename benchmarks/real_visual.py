"""What is left of the person on real clips, without ground truth, and completion PSNR on real frames.

The real clips (default: both videos in ``../shared/data/``) carry no annotations, so they
go through Path B. A copy of the repository (:func:`ego2robot.evaluation.workspace.copy_repo`) gets a ``video``
source (``my_videos``) whose folder holds symlinks to the clips, the synthetic source off,
``robots.use`` = ``--robots`` (default ``panda``), and runs ``snakemake all`` (hands,
segment, episodes, masks, inpaint, depth, render/composite, curation, export, report) with
``--keep-going``. Then, per clip, over the episodes its segment checkpoint lists
(``data/episodes/my_videos/<video>-<k>/``), from the files the workflow wrote: the episode
video ``rgb.mp4``, the masks (``masks.npz``), the inpainted video (``inpaint.npz``: its
region pixels put over the decoded ``rgb.mp4``, :meth:`ego2robot.io.visual.Inpainted.apply`)
and the composite ``data/robot/my_videos/<episode>/<morphology>/composite.mp4`` of the first
morphology:

- ``residual person_ratio`` (:class:`ego2robot.evaluation.residuals.PersonResidual`): the pixels MediaPipe's person segmenter
  (:class:`ego2robot.visual.person_prior.PersonPrior`, general model, P > 0.5) calls person
  in the inpainted video, over those it calls person in the episode video, each summed over
  all frames of the clip's episodes. 0 = the person is gone, 1 = nothing was removed. The
  segmenter is not a reference: it spills onto skin-coloured surfaces and misses sleeves
  (docs/visual.md), so the ratio is an indication, not an error rate. The column
  ``untouch`` is the part of it on pixels more than ``UNTOUCHED_MARGIN_PX`` (15) from the frame's
  fill region, which removal left as they were: an arm the masks missed, or a surface
  (a red floor mat) the segmenter calls person in both videos; the rest is in or at the fill.
  The column ``spill`` is the share of the episode video's person pixels that lie in frames
  where the segmenter calls more than ``SPILL_FRAME_SHARE`` (half) of the frame a person (on the
  kitchen clip: griddle, floor and wall in frames with no arm in view, docs/visual.md), and
  ``rest`` the ratio over the other frames: a diagnostic of the measure, printed beside it,
  not a replacement for it.
- ``residual inpainted_rate`` / ``composite_rate``: among the frames where MediaPipe's hand
  landmarker finds a hand in the episode video, the share where it still finds one in the
  inpainted (composite) frame near an original detection
  (:func:`ego2robot.evaluation.residuals.still_there`): a detection counts when the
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
because the mask is pasted on; :mod:`ego2robot.evaluation.completion`): per clip, a window of ``--window`` frames from the middle of
the clip at the working size (the source's ``max_side_px``, 640 by default), arm-shaped
masks pasted over it and filled, then compared with the real pixels. The shapes are the
ground-truth arm masks of a synthetic episode (``sources.synthetic`` as ``params.yaml``
ships it, ``--shapes-episode``), scaled uniformly to the frame's height, placed
bottom-centred and moved along a smooth random path (a sum of three sinusoids per axis,
seeded per clip: sideways up to ``--path-amplitude`` of the width either way, down up to
that share of the height, so the arm stays attached to the bottom edge), so that the background under a mask shows in other frames as it does
behind a real moving arm. The workflow's fill
(:func:`ego2robot.visual.removal.stage.inpaint_frames` with ``params.yaml``'s ``inpaint``) and the
baseline ``cv2.inpaint`` (Telea, :func:`ego2robot.visual.removal.spatial.inpaint_spatial`) on the
same fill regions are compared inside the pasted mask, leaving out the pixels the person
segmenter calls person in the real frame (there the "known background" is the real arm,
which a fill should not reproduce). Per frame with at least 50 compared pixels: PSNR (peak
255) and SSIM (Gaussian 11 × 11 window, σ = 1.5, per RGB channel, computed on the mask's
bounding box and averaged over the compared pixels; :mod:`ego2robot.evaluation.image_metrics`);
median over frames and clips.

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
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ego2robot import config
from ego2robot.errors import ConfigError
from ego2robot.evaluation import completion as protocol
from ego2robot.evaluation import workspace
from ego2robot.evaluation.image_metrics import psnr, ssim
from ego2robot.evaluation.residuals import SPILL_FRAME_SHARE, UNTOUCHED_MARGIN_PX, PersonResidual, still_there
from ego2robot.evaluation.sheets import evenly_spaced, overlay, tile
from ego2robot.io import video
from ego2robot.io import visual as visual_io
from ego2robot.sources.common import safe_id
from ego2robot.visual.person_prior import MASKS_MODEL, PersonPrior, person_pixels

REPO = config.REPO_ROOT
PARAMS = config.load_params()
DEFAULT_VIDEOS = workspace.REAL_CLIPS
SOURCE = protocol.VIDEO_SOURCE  # the video source params.yaml ships (adapter: video), enabled in the copy
MIN_COMPARED_PX = protocol.MIN_COMPARED_PX  # completion: frames with fewer compared pixels are left out
SHEET_ROWS = 6

Hand = np.ndarray  # (21, 2) image keypoints, pixels
Detector = Callable[[np.ndarray], list[Hand]]


# --------------------------------------------------------------------------- the workflow run


def with_overrides(params: dict, overrides: dict) -> dict:
    """``params`` with ``overrides`` merged in key by key, checked against the schema (a
    misspelt key is a :class:`~ego2robot.errors.ConfigError` naming it)."""
    from omegaconf import OmegaConf

    merged = OmegaConf.merge(OmegaConf.create(params), OmegaConf.create(overrides))
    return config.resolve(OmegaConf.to_container(merged, resolve=False))


def prepare_workdir(
    work: Path, videos: list[Path], max_duration_s: float | None, robots: list[str], overrides: dict | None = None
) -> Path:
    """A copy of the repository in ``work/repo`` with the clips as its only (video) source,
    and ``overrides`` (``--set``) merged into its ``params.yaml``."""
    repo = workspace.video_source_repo(work, videos, max_duration_s, robots, SOURCE)
    print(f"# workflow: {workspace.describe_tree()}, copied to {repo}", flush=True)
    if overrides:
        workspace.set_params(repo, overrides)
        print(f"# params.yaml overrides (--set): {json.dumps(overrides)}", flush=True)
    return repo


def run_workflow(repo: Path, cores: int) -> bool:
    """``snakemake all`` in ``repo`` (``--keep-going``); whether every job succeeded. A failure
    is reported with the tail of Snakemake's output, and the files that were written are
    still measured."""
    return workspace.run_snakemake(repo, ["all"], cores, "real_visual_snakemake.log")


def clip_episodes(repo: Path, clip: Path) -> tuple[str, list[Path]]:
    """(the clip's video id, its episode folders in order) from its segment checkpoint."""
    name = safe_id(clip.stem)
    segments_file = repo / "data" / "segments" / SOURCE / f"{name}.json"
    if not segments_file.is_file():
        return name, []
    segments = json.loads(segments_file.read_text())["segments"]
    folders = [repo / "data" / "episodes" / SOURCE / s["episode"] for s in segments]
    return name, [f for f in folders if (f / "episode.json").is_file()]


# --------------------------------------------------------------------------- hands and person


class StaticHands:
    """MediaPipe's hand landmarker with palm detection on every frame (no tracking state):
    RGB frame → the (21, 2) pixel keypoints of each hand found."""

    def __init__(self, settings: dict | None) -> None:
        from mediapipe.python.solutions import hands as mp_hands

        from ego2robot.hands.mediapipe_estimator import MediaPipeSettings

        s = MediaPipeSettings.from_dict(settings)
        self._hands = mp_hands.Hands(
            static_image_mode=True,
            max_num_hands=s.max_hands,
            model_complexity=s.model_complexity,
            min_detection_confidence=s.min_detection_confidence,
        )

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


@dataclass
class ClipResidual:
    """Counts over a clip's episodes."""

    person: PersonResidual = field(default_factory=PersonResidual)  # the episode video against the inpainted one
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


def measure_episode(episode: Path, repo: Path, morphology: str, tracking: bool, counts: ClipResidual) -> None:
    """Add one episode's person pixels and hand detections to ``counts``."""
    settings = PARAMS["hands"]["settings"].get("builtin")
    make: Callable[[], Detector] = (lambda: TrackingHands(settings)) if tracking else (lambda: StaticHands(settings))
    original, filled, composite = episode_videos(episode, repo, morphology)
    regions = visual_io.read_inpainted(repo / "data" / "visual" / SOURCE / episode.name / "inpaint.npz").region_masks
    detectors = [make(), make(), make()]  # one fresh landmarker per video
    with PersonPrior(MASKS_MODEL) as prior:
        for t, frame in enumerate(original):
            inpainted = next(filled)
            composed = next(composite, None) if composite is not None else None
            counts.frames += 1
            counts.every.append((episode, t))
            counts.person.add(person_pixels(prior(frame)), person_pixels(prior(inpainted)), regions[t])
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
        rows.append(
            np.hstack(
                [
                    tile(frame, name),
                    tile(overlay(frame, mask), "masks"),
                    tile(filled, "inpainted"),
                    tile(composed, morphology if composite_file.is_file() else "no composite"),
                ]
            )
        )
    if rows:
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), cv2.cvtColor(np.vstack(rows), cv2.COLOR_RGB2BGR))


def residuals(repo: Path, clips: list[Path], tracking: bool, out: Path) -> None:
    """The residual figures of every clip, and its contact sheet."""
    morphology = workspace.first_morphology(repo)
    ratios, rest_ratios, inpainted_rates, composite_rates = [], [], [], []
    print(
        f"{'clip':<22} {'episodes':>8} {'frames':>6} {'hand fr':>7} {'person':>7} {'untouch':>7} {'spill':>6}"
        f" {'rest':>6} {'inpaint':>7} {'compos':>7} {'s':>5}"
    )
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
        ratios.append(counts.person.ratio)
        rest_ratios.append(counts.person.rest_ratio)
        if counts.hand_frames:  # a clip where the landmarker never finds a hand says nothing here
            inpainted_rates.append(counts.inpainted_rate)
        if counts.composite_frames:
            composite_rates.append(counts.composite_rate)
        print(
            f"{name:<22} {len(episodes):>8} {counts.frames:>6} {counts.hand_frames:>7} {counts.person.ratio:>7.3f}"
            f" {counts.person.untouched_ratio:>7.3f} {counts.person.spill_share:>6.3f} {counts.person.rest_ratio:>6.3f} {counts.inpainted_rate:>7.3f} {counts.composite_rate:>7.3f} {time.perf_counter() - start:>5.0f}",
            flush=True,
        )
    print(
        "# untouch: the part of person on pixels more than"
        f" {UNTOUCHED_MARGIN_PX} px from the fill region (a missed arm, or a surface called person in both videos)"
    )
    print(
        f"# spill: share of the original's person pixels in frames the segmenter calls more than {SPILL_FRAME_SHARE:.0%}"
        f" a person; rest: person over the other frames; rest median={median(rest_ratios):.3f}"
    )
    print(
        f"# contact sheets: {out}/<clip>.png; composites of {morphology}; hand rates over the {len(inpainted_rates)}"
        " clips where the landmarker found a hand in the original"
    )
    print(f"residual person_ratio={median(ratios):.3f}")
    print(f"residual inpainted_rate={median(inpainted_rates):.3f} composite_rate={median(composite_rates):.3f}")


def median(values: list[float]) -> float:
    return float(np.median(values)) if values else float("nan")


# --------------------------------------------------------------------------- completion


def completion(clips: list[Path], length: int, shapes_episode: str, amplitude: float, seed: int) -> None:
    """Completion PSNR / SSIM of the workflow's fill and of ``cv2.inpaint`` on every clip."""
    from ego2robot.visual.removal.spatial import inpaint_spatial
    from ego2robot.visual.removal.stage import inpaint_frames

    start = time.perf_counter()
    shapes = protocol.arm_shapes(shapes_episode, PARAMS)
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
    print(
        f"{'clip':<22} {'frames':>6} {'size':>8} {'mask%':>6} {'person%':>7} {'PSNR':>6} {'SSIM':>6}"
        f" {'cv2':>6} {'cv2SSIM':>7} {'framePSNR':>9} {'s':>5}"
    )
    for index, clip in enumerate(clips):
        start = time.perf_counter()
        frames = protocol.window(clip, length, PARAMS, SOURCE)
        height, width = frames.shape[1:3]
        masks = protocol.pasted_masks(shapes, (width, height), len(frames), seed + index, amplitude)
        person = protocol.person_masks(frames)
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
                out[f"{key}_ssim" if key else "ssim"].append(ssim(fill, frames[t], compared))
                out[f"{key}_frame" if key else "frame"].append(value - 10 * np.log10(share))
        for key, values in out.items():
            totals[key].extend(values)
        print(
            f"{safe_id(clip.stem):<22} {len(out['psnr']):>6} {width:>4}x{height:<3} {100 * masks.mean():>6.1f}"
            f" {100 * excluded / max(masks.sum(), 1):>7.1f} {median(out['psnr']):>6.2f} {median(out['ssim']):>6.3f}"
            f" {median(out['baseline']):>6.2f} {median(out['baseline_ssim']):>7.3f} {median(out['frame']):>9.2f}"
            f" {time.perf_counter() - start:>5.0f}",
            flush=True,
        )
    print(
        f"# completion frame_psnr_median={median(totals['frame']):.2f} baseline_frame_psnr_median="
        f"{median(totals['baseline_frame']):.2f} baseline_ssim_median={median(totals['baseline_ssim']):.3f}"
        " (whole-frame PSNR, as ProPainter 34.43 / E2FGVI 33.71 on YouTube-VOS)"
    )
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
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a params.yaml key for the workflow run and the completion fill, e.g. masks.segmenter=sam3 "
        "(repeatable; a plug-in's weights come from its settings' local folder)",
    )
    args = parser.parse_args()
    global PARAMS
    overrides = workspace.parse_overrides(args.overrides)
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
