"""The visual stages stream an episode in blocks and give what a whole-episode run gives."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from ego2robot.config import load_params
from ego2robot.io import video
from ego2robot.io import visual as visual_io
from ego2robot.visual.masks import stage as masks_stage
from ego2robot.visual.masks.postprocess import postprocess_packed
from ego2robot.visual.removal import stage as inpaint_stage
from ego2robot.visual.removal.fill import inpaint_video

INPAINT = load_params()["inpaint"]  # the shipped section, whose fill settings the tests vary
BUILTIN = INPAINT["settings"]["builtin"]


def _write_masks(path, masks: np.ndarray) -> None:
    """``masks.npz`` as the masks stage writes it (packed bits)."""
    visual_io.write_mask_bits(path, visual_io.pack(masks), masks.shape[2])


def _moving_square_video(num_frames: int = 24, height: int = 48, width: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """A textured scene panning by one pixel per frame with a dark square moving across it."""
    texture = cv2.GaussianBlur(np.random.default_rng(3).uniform(0, 255, (height, width + num_frames, 3)), (0, 0), 1.5)
    texture = cv2.normalize(texture, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    frames = np.stack([texture[:, t : t + width] for t in range(num_frames)])
    masks = np.zeros((num_frames, height, width), bool)
    for t in range(num_frames):
        x = 4 + 2 * t
        masks[t, 14:30, x : x + 12] = True
    frames[masks] = 20
    return frames, masks


def test_iter_chunks_returns_the_frames_of_each_overlapping_range(tmp_path):
    frames = [np.full((8, 8, 3), 9 * i, np.uint8) for i in range(20)]
    video.write_video(tmp_path / "v.mp4", frames, 10.0)
    whole = video.read_frames(tmp_path / "v.mp4")
    ranges = [(0, 8), (5, 13), (12, 20), (15, 30)]
    got = list(video.iter_chunks(tmp_path / "v.mp4", ranges))
    assert [(s, len(c)) for s, c in got] == [(0, 8), (5, 8), (12, 8), (15, 5)]  # the last cut at the end
    for start, chunk in got:
        assert np.array_equal(chunk, whole[start : start + len(chunk)])
    with pytest.raises(ValueError, match="sorted"):
        list(video.iter_chunks(tmp_path / "v.mp4", [(5, 8), (0, 3)]))


def test_packed_postprocess_reads_the_kernel_shape_and_the_temporal_close():
    rng = np.random.default_rng(0)
    T, H, W = 40, 20, 37  # W not a multiple of 8: the packed rows carry padding bits
    yy, xx = np.mgrid[:H, :W]
    masks = np.stack(
        [(yy - rng.integers(5, 15)) ** 2 + (xx - rng.integers(5, 30)) ** 2 < rng.integers(2, 8) ** 2 for _ in range(T)]
    )
    masks[5:7] = False  # a gap that (i) fills
    masks[30:35] = False  # one too long to fill
    masks[12] &= yy < 8  # a small frame that (ii) replaces
    closed = {}
    for shape, k in (("ellipse", 3), ("rect", 3), ("ellipse", 0)):
        params = {
            "max_gap_fill_frames": 3,
            "min_area_ratio": 0.5,
            "median_window_frames": 11,
            "keep_own_pixels": True,
            "close_kernel_px": 5,
            "close_kernel_shape": shape,
            "temporal_close_frames": k,
        }
        bits = visual_io.pack(masks)
        closed[shape, k] = visual_io.unpack(postprocess_packed(bits, W, params), W)
        assert not (bits[:, :, -1] & 0b111).any()  # the 3 padding bits of each row stay 0
    assert not np.array_equal(closed["ellipse", 3], closed["rect", 3])  # the kernel's shape is read
    assert not np.array_equal(closed["ellipse", 3], closed["ellipse", 0])  # and the temporal close


def _held_still_video(num_frames: int = 24, height: int = 48, width: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """The panning scene of :func:`_moving_square_video` with the square held still in the
    view (an arm that moves with the head): behind it no frame sees, so the spatial fill is
    carried from block to block."""
    frames, _ = _moving_square_video(num_frames, height, width)
    frames = np.stack(
        [
            cv2.GaussianBlur(
                np.random.default_rng(3).uniform(0, 255, (height, width + 2 * num_frames, 3)), (0, 0), 1.5
            )[:, 2 * t : 2 * t + width]
            for t in range(num_frames)
        ]
    )
    frames = cv2.normalize(frames, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    masks = np.zeros((num_frames, height, width), bool)
    masks[:, 16:40, 20:44] = True
    frames[masks] = 20
    return frames, masks


@pytest.mark.parametrize("scene", ["moving square", "held still"])
def test_block_by_block_inpaint_equals_the_whole_episode(tmp_path, scene):
    frames, masks = _moving_square_video() if scene == "moving square" else _held_still_video()
    folder = tmp_path / "episode"
    folder.mkdir()
    video.write_video(folder / "rgb.mp4", frames, 10.0)
    meta = {
        "source": "s",
        "episode": "e",
        "fps": 10.0,
        "width": 64,
        "height": 48,
        "num_frames": len(frames),
        "instruction": "",
        "hands": [],
        "K": [[60, 0, 31.5], [0, 60, 23.5], [0, 0, 1]],
    }
    (folder / "episode.json").write_text(json.dumps(meta))
    _write_masks(tmp_path / "masks.npz", masks)
    # exact masks on a 64 × 48 frame: the 2 px source margin they call for (the shipped 10 px,
    # against a segmenter's missed rim, leaves a 64-px-wide scene little to copy from)
    settings = {
        **BUILTIN,
        "max_offset_frames": 6,
        "min_offset_frames": 2,
        "max_sources": 4,
        "min_inliers": 8,
        "source_margin_px": 2,
    }
    if scene == "held still":  # PatchMatch carried with the camera (an option; docs/visual.md)
        settings = {**settings, "spatial_method": "patchmatch", "spatial_carry": True}
    params = {**INPAINT, "block_frames": 5, "settings": {"builtin": settings}}
    inpaint_stage.run_inpaint(folder, tmp_path / "masks.npz", tmp_path / "inpaint.npz", params)
    decoded = video.read_frames(folder / "rgb.mp4")
    whole = inpaint_video(decoded, masks, settings)
    if scene == "moving square":
        assert (whole.regions & ~whole.unseen).sum() > 0.5 * whole.regions.sum()  # mostly copied from other frames
    else:  # the spatial fill is carried across the blocks' edges, as in the whole episode
        assert whole.unseen[:, 24:32, 28:36].all()
        redrawn = inpaint_video(decoded, masks, {**settings, "spatial_carry": False})
        assert not np.array_equal(redrawn.frames[5:], whole.frames[5:])
    store = visual_io.read_inpainted(tmp_path / "inpaint.npz")
    assert np.array_equal(store.region, whole.regions)
    for t in range(len(frames)):
        assert np.array_equal(store.apply(t, decoded[t]), whole.frames[t]), t
    # blocks of 5 targets read 6 context frames either side: windows, not the episode
    assert inpaint_stage.inpaint_blocks(24, 5, 6)[1] == (range(5, 10), (0, 16))


def test_export_resizes_frames_and_rescales_the_intrinsics(tmp_path):
    from ego2robot.export.stage import episode_pieces
    from ego2robot.io.episode import EpisodeMeta
    from ego2robot.io.rendered import RenderedEpisode

    n = 6
    video.write_video(tmp_path / "composite.mp4", [np.full((48, 64, 3), 10 * t, np.uint8) for t in range(n)], 10.0)
    K = [[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]]
    meta = EpisodeMeta(
        source="s", episode="e", fps=10.0, width=64, height=48, num_frames=n, instruction="pick", hands=["right"], K=K
    )
    tcp = np.tile(np.eye(4), (n, 2, 1, 1))
    tcp[:, :, 2, 3] = 0.5
    rendered = RenderedEpisode(meta, tcp, np.full((n, 2), 0.05), np.tile(np.eye(4), (n, 1, 1)))
    size = video.working_size(64, 48, 32)
    (piece,), dropped = episode_pieces(rendered, tmp_path, np.ones(n, bool), 1.0, "subsample", "h2r_x", {}, size)
    assert dropped == []
    frames = list(piece.frames())
    assert size == (32, 24) and all(f.shape == (24, 32, 3) for f in frames) and len(frames) == n
    fx, fy, cx, cy = piece.data["camera.intrinsics"][0]
    # half the size: f halves, and the principal point follows the pixel centres (c + ½)/2 − ½
    assert (fx, fy) == (30.0, 30.0) and (cx, cy) == (15.5, 11.5)


def test_masks_of_a_video_shorter_than_its_episode_json_fail_in_one_line(tmp_path):
    from ego2robot.errors import InputError
    from ego2robot.io import tables

    video.write_video(tmp_path / "rgb.mp4", [np.zeros((48, 64, 3), np.uint8)] * 10, 10.0)
    meta = {
        "source": "s",
        "episode": "e",
        "fps": 10.0,
        "width": 64,
        "height": 48,
        "num_frames": 12,
        "instruction": "",
        "hands": [],
        "K": [[60, 0, 31.5], [0, 60, 23.5], [0, 0, 1]],
    }
    (tmp_path / "episode.json").write_text(json.dumps(meta))
    tables.write_table(tmp_path / "hands.parquet", tables.hands_table({}, {}))
    from ego2robot.config import load_params

    with pytest.raises(InputError, match="decoded 10 frames, episode.json says 12"):
        masks_stage.run_masks(tmp_path, tmp_path / "masks.npz", load_params()["masks"])
    assert not (tmp_path / "masks.npz").exists()


def _episode_folder(folder, frames, provenance, hands=()):
    from ego2robot.io import tables

    folder.mkdir()
    video.write_video(folder / "rgb.mp4", frames, 10.0)
    meta = {
        "source": "s",
        "episode": "e",
        "fps": 10.0,
        "width": frames.shape[2],
        "height": frames.shape[1],
        "num_frames": len(frames),
        "instruction": "",
        "hands": list(hands),
        "K": [[60, 0, 31.5], [0, 60, 23.5], [0, 0, 1]],
        "provenance": provenance,
    }
    (folder / "episode.json").write_text(json.dumps(meta))
    tables.write_table(folder / "hands.parquet", tables.hands_table({}, {}))
    return folder


@pytest.mark.parametrize("provenance", [{"adapter": "synthetic"}, {"adapter": "folder", "seed": 1, "kind": "right"}])
def test_rendered_pixels_never_load_the_person_prior(tmp_path, monkeypatch, provenance):
    """On synthetic-renderer frames the masks stage switches the prior off and the inpainter
    copies from frames with an empty mask without asking it (person_prior.synthetic_pixels)."""
    from ego2robot.config import load_params
    from ego2robot.visual import person_prior
    from ego2robot.visual.masks import segmenter

    def refuse(*args, **kwargs):
        raise AssertionError("the person prior was loaded for rendered pixels")

    monkeypatch.setattr(person_prior.PersonPrior, "__init__", refuse)
    frames, masks = _moving_square_video()
    masks[8:16] = False  # frames the segmenter found nothing in
    folder = _episode_folder(tmp_path / "episode", frames, provenance)
    seen = []
    real_segment = segmenter.segment_arms
    monkeypatch.setattr(segmenter, "segment_arms", lambda *a: seen.append(a[4]) or real_segment(*a))
    masks_stage.run_masks(folder, tmp_path / "masks.npz", load_params()["masks"])
    assert seen and all(settings.person_prior is False for settings in seen)
    _write_masks(tmp_path / "masks.npz", masks)
    settings = {**BUILTIN, "max_offset_frames": 6, "min_offset_frames": 2, "max_sources": 4, "min_inliers": 8}
    params = {**INPAINT, "block_frames": 24, "settings": {"builtin": settings}}
    inpaint_stage.run_inpaint(folder, tmp_path / "masks.npz", tmp_path / "inpaint.npz", params)
    decoded = video.read_frames(folder / "rgb.mp4")
    whole = inpaint_video(decoded, masks, settings)  # every frame a source
    store = visual_io.read_inpainted(tmp_path / "inpaint.npz")
    for t in range(len(frames)):
        assert np.array_equal(store.apply(t, decoded[t]), whole.frames[t]), t


def test_real_pixels_ask_the_person_prior_before_copying_from_an_empty_mask(tmp_path, monkeypatch):
    """Recorded video: a frame with an empty mask is a source only where the prior sees no
    person; a prior that sees one everywhere leaves those frames out."""
    from ego2robot.visual import person_prior

    class EverywhereAPerson:
        def __init__(self, *args, **kwargs):
            pass

        def __call__(self, rgb):
            return np.ones(rgb.shape[:2], np.float32)

    monkeypatch.setattr(person_prior, "PersonPrior", EverywhereAPerson)
    frames, masks = _moving_square_video()
    masks[8:16] = False
    folder = _episode_folder(tmp_path / "episode", frames, {"adapter": "video"})
    _write_masks(tmp_path / "masks.npz", masks)
    settings = {**BUILTIN, "max_offset_frames": 6, "min_offset_frames": 2, "max_sources": 4, "min_inliers": 8}
    params = {**INPAINT, "block_frames": 24, "settings": {"builtin": settings}}
    inpaint_stage.run_inpaint(folder, tmp_path / "masks.npz", tmp_path / "inpaint.npz", params)
    decoded = video.read_frames(folder / "rgb.mp4")
    sources = masks.reshape(len(masks), -1).any(axis=1)
    expected = inpaint_video(decoded, masks, settings, sources=sources)
    anywhere = inpaint_video(decoded, masks, settings)
    store = visual_io.read_inpainted(tmp_path / "inpaint.npz")
    assert any(not np.array_equal(e, a) for e, a in zip(expected.frames, anywhere.frames))  # the choice matters here
    for t in range(len(frames)):
        assert np.array_equal(store.apply(t, decoded[t]), expected.frames[t]), t


def _cut_episodes(tmp_path, frames, masks, cuts, source_file="/videos/kitchen.mp4"):
    """Episodes cut from one video at ``cuts`` ([start, end) frame ranges), as Path B cuts
    them: their folders (with ``frame_range`` provenance) and masks files."""
    out = []
    for k, (a, b) in enumerate(cuts):
        provenance = {
            "adapter": "video",
            "path": "B",
            "video": "kitchen",
            "source_file": source_file,
            "frame_range": [a, b],
        }
        folder = _episode_folder(tmp_path / f"kitchen-{k:03d}", frames[a:b], provenance)
        _write_masks(tmp_path / f"masks-{k:03d}.npz", masks[a:b])
        out.append({"episode": str(folder), "masks": str(tmp_path / f"masks-{k:03d}.npz")})
    return out


def _panning_scene_with_a_held_arm(num_frames=36, height=48, width=64):
    """A scene panning by one pixel per frame; over frames 12–23 a wide square is held still
    in the view (an arm moving with the head), so much of what it hides shows only in the
    frames before and after; elsewhere a small square in a corner (every mask non-empty)."""
    texture = cv2.GaussianBlur(np.random.default_rng(5).uniform(0, 255, (height, width + num_frames, 3)), (0, 0), 1.5)
    texture = cv2.normalize(texture, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    clean = np.stack([texture[:, t : t + width] for t in range(num_frames)])
    masks = np.zeros((num_frames, height, width), bool)
    masks[:, 40:46, 2:8] = True
    masks[12:24, 12:36, 18:46] = True
    frames = clean.copy()
    frames[masks] = 20
    return frames, masks, clean


def test_adjacent_episodes_are_sources_and_blocks_give_the_whole_video_fill(tmp_path):
    """Path B: the frames of the episodes cut just before and after extend the video as
    sources only; block by block the stored fill equals the fill of the extended video in
    one piece, and it sees more of the background than the episode alone."""
    from ego2robot.visual.removal.regions import fill_regions

    frames, masks, clean = _panning_scene_with_a_held_arm()
    before, middle, after = _cut_episodes(tmp_path, frames, masks, [(0, 12), (12, 24), (24, 36)])
    settings = {**BUILTIN, "max_offset_frames": 8, "min_offset_frames": 2, "max_sources": 6, "min_inliers": 8}
    params = {**INPAINT, "block_frames": 5, "settings": {"builtin": settings}}
    adjacent = {"before": [before], "after": [after]}
    inpaint_stage.run_inpaint(middle["episode"], middle["masks"], tmp_path / "with.npz", params, adjacent)
    inpaint_stage.run_inpaint(middle["episode"], middle["masks"], tmp_path / "alone.npz", params)

    decoded = [video.read_frames(f"{e['episode']}/rgb.mp4") for e in (before, middle, after)]
    extended = np.concatenate([decoded[0][-8:], decoded[1], decoded[2][:8]])
    whole = inpaint_video(extended, masks[4:32], settings, targets=range(8, 20))
    with_adjacent = visual_io.read_inpainted(tmp_path / "with.npz")
    alone = visual_io.read_inpainted(tmp_path / "alone.npz")
    for t in range(12):
        assert np.array_equal(with_adjacent.apply(t, decoded[1][t]), whole.frames[8 + t]), t
    assert whole.unseen[8:20].sum() < 0.5 * inpaint_video(decoded[1], masks[12:24], settings).unseen.sum()

    def error(store):  # mean |fill − clean scene| over the held square
        region = fill_regions(masks[12:24], 4) & (np.arange(48)[:, None] > 20)[None] & (np.arange(64) > 10)[None, None]
        filled = np.stack([store.apply(t, decoded[1][t]) for t in range(12)]).astype(float)
        return np.abs(filled - clean[12:24])[region].mean()

    assert error(with_adjacent) < 0.75 * error(alone)  # 12.0 against 20.0 grey levels


def test_adjacent_episodes_that_do_not_meet_the_episode_are_not_sources(tmp_path):
    from ego2robot.errors import InputError

    frames, masks, _ = _panning_scene_with_a_held_arm()
    for name in ("gap", "other", "joined"):
        (tmp_path / name).mkdir()
    # a gap of two frames before the middle episode, and one cut from another video after it
    before, middle = _cut_episodes(tmp_path / "gap", frames, masks, [(0, 10), (12, 24)])
    (after,) = _cut_episodes(tmp_path / "other", frames, masks, [(24, 36)], source_file="/videos/other.mp4")
    settings = {**BUILTIN, "max_offset_frames": 8, "min_offset_frames": 2, "max_sources": 6, "min_inliers": 8}
    params = {**INPAINT, "block_frames": 5, "settings": {"builtin": settings}}
    inpaint_stage.run_inpaint(middle["episode"], middle["masks"], tmp_path / "alone.npz", params)
    inpaint_stage.run_inpaint(
        middle["episode"], middle["masks"], tmp_path / "with.npz", params, {"before": [before], "after": [after]}
    )
    assert (tmp_path / "alone.npz").read_bytes() == (tmp_path / "with.npz").read_bytes()
    # an adjacent episode whose masks do not fit its video: one line naming the file
    (joined,) = _cut_episodes(tmp_path / "joined", frames, masks, [(0, 12)])
    _write_masks(tmp_path / "bad.npz", masks[:5])
    with pytest.raises(InputError, match=r"bad\.npz.*do not match"):
        inpaint_stage.run_inpaint(
            middle["episode"],
            middle["masks"],
            tmp_path / "x.npz",
            params,
            {"before": [{**joined, "masks": str(tmp_path / "bad.npz")}]},
        )
    assert not (tmp_path / "x.npz").exists()
