"""Hand removal against the synthetic clean plate, and the inpaint file round trip."""

from __future__ import annotations

import numpy as np
import pytest

from ego2robot import config
from ego2robot.errors import ConfigError
from ego2robot.evaluation.image_metrics import psnr
from ego2robot.io import visual as visual_io
from ego2robot.visual.removal import stage
from ego2robot.visual.removal.fill import inpaint_video
from ego2robot.visual.removal.settings import BuiltinInpainterSettings
from ego2robot.visual.removal.spatial import inpaint_spatial
from tests.shipped_settings import shipped_settings

PARAMS = config.load_params()
EXACT_MASKS = {"source_margin_px": 2}


def builtin(**overrides) -> BuiltinInpainterSettings:
    """The shipped built-in inpainter's settings with ``overrides``."""
    return shipped_settings(BuiltinInpainterSettings, **overrides)


@pytest.fixture(scope="module")
def inpainted(request):
    from tests.conftest import GT_CONFIG
    from tests.helpers import generated_episode

    ep = generated_episode(GT_CONFIG, "right-000")
    # Every third frame filled (the others are sources only, returned unchanged): the
    # baseline comparison reads every sixth, and a third of the fill's time is enough. The
    # masks are the ground truth, with no missed rim to keep out: a 2 px margin copies all
    # the background exact masks leave (10 px costs 1 dB here, docs/visual.md).
    return ep, inpaint_video(
        ep.rendered.rgb, ep.rendered.arm_mask, builtin(**EXACT_MASKS), targets=range(0, ep.meta.num_frames, 3)
    )


def test_pixels_outside_the_fill_region_are_bit_identical(inpainted):
    ep, result = inpainted
    assert result.regions.shape == ep.rendered.arm_mask.shape
    assert (result.regions >= ep.rendered.arm_mask).all()  # the region covers the mask
    assert np.array_equal(result.frames[~result.regions], ep.rendered.rgb[~result.regions])
    filled = result.regions[::3]
    assert filled.any() and not np.array_equal(
        result.frames[::3][filled], ep.rendered.rgb[::3][filled]
    )  # the targets were filled


def test_background_seen_elsewhere_beats_the_spatial_baseline(inpainted):
    ep, result = inpainted
    ours, baseline, seen_ours = [], [], []
    for t in range(0, ep.meta.num_frames, 6):
        mask = ep.rendered.arm_mask[t]
        if not mask.any():
            continue
        plate = ep.rendered.clean_plate[t]
        spatial = inpaint_spatial(ep.rendered.rgb[t], result.regions[t])
        ours.append(psnr(result.frames[t], plate, mask))
        baseline.append(psnr(spatial, plate, mask))
        seen = mask & ~result.unseen[t]
        if seen.sum() > 100:
            seen_ours.append(psnr(result.frames[t], plate, seen) - psnr(spatial, plate, seen))
    assert np.median(ours) > np.median(baseline) + 1.0
    # where another frame saw the background, copying it is far better than guessing
    assert np.median(seen_ours) > 4.0


def test_unknown_setting_is_named():
    frames = np.zeros((2, 8, 8, 3), np.uint8)
    with pytest.raises(ConfigError, match="inpaint.settings.builtin.dilation"):
        inpaint_video(frames, np.zeros((2, 8, 8), bool), {**PARAMS["inpaint"]["settings"]["builtin"], "dilation": 3})


def _smooth_texture(seed: int, shape: tuple[int, int, int] = (96, 128, 3)) -> np.ndarray:
    """Blurred random colours spread to 0…255: corners for the tracker, no flat areas."""
    import cv2

    texture = cv2.GaussianBlur(np.random.default_rng(seed).uniform(0, 255, shape), (0, 0), 2.0)
    return cv2.normalize(texture, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)


def test_a_static_camera_fills_from_the_frame_the_occluder_left(tmp_path):
    texture = _smooth_texture(0)
    frames = np.repeat(texture[None], 10, axis=0)
    masks = np.zeros((10, 96, 128), bool)
    for t in range(10):  # a white block sliding right over a smooth random texture
        masks[t, 20:60, 8 + 8 * t : 32 + 8 * t] = True
        frames[t][masks[t]] = 255
    result = inpaint_video(frames, masks, builtin(mask_dilation_px=1))
    inside = masks[5]
    assert not result.unseen[5].any()  # frames 2 and 8 saw all of it
    assert np.abs(result.frames[5][inside].astype(int) - texture[inside]).mean() < 1.0


def test_the_trace_says_how_far_each_pixel_was_copied_from_and_changes_nothing():
    texture = _smooth_texture(0)
    frames = np.repeat(texture[None], 10, axis=0)
    masks = np.zeros((10, 96, 128), bool)
    for t in range(10):  # a block sliding 8 px per frame: frames 3 and 7 see all of frame 5's but its middle
        masks[t, 20:60, 8 + 8 * t : 32 + 8 * t] = True
        frames[t][masks[t]] = 255
    settings = builtin(mask_dilation_px=1, **EXACT_MASKS)
    plain, traced = inpaint_video(frames, masks, settings), inpaint_video(frames, masks, settings, trace=True)
    assert plain.source_offset is None and np.array_equal(plain.frames, traced.frames)
    copied = traced.regions & ~traced.unseen
    assert (traced.source_offset[~copied] == 0).all()
    assert (traced.source_offset[copied] >= 2).all() and (traced.source_offset[copied] <= 90).all()
    assert (traced.source_offset[5][masks[5]] == 2).mean() > 0.9  # the nearest allowed frames saw it


def test_a_narrower_source_margin_copies_more_of_the_background():
    texture = _smooth_texture(2)
    frames = np.repeat(texture[None], 5, axis=0)
    masks = np.zeros((5, 96, 128), bool)
    for t in range(5):  # a block sliding 3 px per frame: frames 0 and 4 flank frame 2
        masks[t, 20:60, 40 + 3 * t : 64 + 3 * t] = True
        frames[t][masks[t]] = 0
    unseen_columns = {}
    for margin in (1, 4):
        settings = builtin(mask_dilation_px=1, source_margin_px=margin, min_offset_frames=2, max_offset_frames=2)
        result = inpaint_video(frames, masks, settings)
        unseen_columns[margin] = int(result.unseen[2, 40].sum())
        copied = masks[2] & ~result.unseen[2]
        assert np.abs(result.frames[2][copied].astype(int) - texture[copied]).mean() < 1.0  # copies, not guesses
    # Each side's margin widens the never-seen band by the margin's difference.
    assert unseen_columns[4] - unseen_columns[1] == 2 * (4 - 1)


def test_a_wider_source_margin_keeps_an_arm_rim_the_masks_missed_out_of_the_fill():
    # A pink arm slides across a textured wall; every mask misses the arm's outer 5 px, as a
    # segmenter's boundary does here and there. A 2 px source margin (shipped: it copies more
    # of the background) copies that rim into the target (13–19 % of the fill region pink,
    # by arm speed); a 10 px margin keeps it out (docs/visual.md weighs the two).
    import cv2

    texture = _smooth_texture(3)
    T, rim = 16, 5
    frames = np.repeat(texture[None], T, axis=0)
    arm = np.zeros((T, 96, 128), bool)
    for t in range(T):
        arm[t, 24:72, 10 + 2 * t : 40 + 2 * t] = True
        frames[t][arm[t]] = (230, 120, 160)
    element = np.ones((2 * rim + 1, 2 * rim + 1), np.uint8)
    masks = np.stack([cv2.erode(a.astype(np.uint8), element) > 0 for a in arm])  # the arm less its rim
    pink = np.array([230, 120, 160])
    left = {}
    for margin in (2, 10):
        result = inpaint_video(frames, masks, builtin(source_margin_px=margin, flow_refine=False), targets=range(7, 9))
        region = result.regions[7]
        left[margin] = float((np.abs(result.frames[7][region].astype(int) - pink).max(axis=1) < 40).mean())
    assert left[2] > 0.1
    assert left[10] < 0.01


def test_inpaint_file_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    frames = rng.integers(0, 255, (3, 6, 10, 3), dtype=np.uint8)
    region = rng.uniform(size=(3, 6, 10)) < 0.3
    filled = frames.copy()
    filled[region] = 7
    pixels = [filled[t][region[t]] for t in range(3)]
    visual_io.write_inpainted_parts(tmp_path / "inpaint.npz", visual_io.pack(region), pixels, region.shape[2])
    store = visual_io.read_inpainted(tmp_path / "inpaint.npz")
    for t in range(3):
        assert np.array_equal(store.apply(t, frames[t]), filled[t])
    visual_io.write_mask_bits(tmp_path / "masks.npz", visual_io.pack(region), region.shape[2])
    masks = visual_io.open_masks(tmp_path / "masks.npz")
    assert np.array_equal(masks.frames(0, len(masks)), region)


def test_missing_plugin_is_a_config_error():
    plugin = {"mask_dilation": 4, "context_frames": 40}
    params = {**PARAMS["inpaint"], "method": "no_such_inpainter", "settings": {"no_such_inpainter": plugin}}
    with pytest.raises(ConfigError, match="inpaint.method.*no_such_inpainter"):
        stage.inpaint_frames(np.zeros((1, 4, 4, 3), np.uint8), np.zeros((1, 4, 4), bool), params)


@pytest.mark.parametrize("key", ["mask_dilation", "context_frames"])
def test_a_plugin_inpainter_without_the_stage_keys_is_a_one_line_error(key):
    # The stage reads these two of a plug-in's settings; the code has no fallback value.
    from ego2robot.visual.removal.settings import inpaint_context_frames

    plugin = {k: v for k, v in {"mask_dilation": 4, "context_frames": 40}.items() if k != key}
    params = {**PARAMS["inpaint"], "method": "other", "settings": {"other": plugin}}
    with pytest.raises(ConfigError, match=rf"^params\.yaml: inpaint\.settings\.other\.{key}: missing") as info:
        inpaint_context_frames(params)
        stage.inpaint_frames(np.zeros((1, 4, 4, 3), np.uint8), np.zeros((1, 4, 4), bool), params)
    assert "\n" not in str(info.value)


def _texture(h: int, w: int, seed: int = 0) -> np.ndarray:
    """Smooth random RGB texture (structure at a few pixels, as real surfaces have)."""
    import cv2

    noise = np.random.default_rng(seed).uniform(0, 255, (h, w, 3)).astype(np.float32)
    return np.clip(cv2.GaussianBlur(noise, (0, 0), 2.0) * 3 - 255, 0, 255).astype(np.uint8)


def test_flow_refinement_corrects_what_the_homography_left():
    """A source that the homography misregisters by (2.5, 1.5) px (parallax, in a real
    clip): the flow measured around the region, carried into it, brings the source's
    pixels inside the region back onto the target's."""
    import cv2

    from ego2robot.visual.removal.registration import refine_source

    target = _texture(96, 128)
    shifted = cv2.warpAffine(target, np.float32([[1, 0, 2.5], [0, 1, 1.5]]), (128, 96), borderMode=cv2.BORDER_REFLECT)
    region = np.zeros((96, 128), bool)
    region[36:60, 50:80] = True
    seen = np.ones((96, 128), np.uint8)
    settings = builtin(gain_compensation=False)
    refined, _ = refine_source(
        target, region, shifted, seen, settings, cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_FAST)
    )
    assert psnr(refined, target, region) > psnr(shifted, target, region) + 4.0


def test_gain_compensation_matches_the_exposure():
    from ego2robot.visual.removal.registration import refine_source

    target = _texture(64, 64, seed=1)
    darker = (target * 0.8).astype(np.uint8)
    region = np.zeros((64, 64), bool)
    region[24:40, 24:40] = True
    refined, _ = refine_source(target, region, darker, np.ones((64, 64), np.uint8), builtin(flow_refine=False))
    assert psnr(refined, target, region) > psnr(darker, target, region) + 10.0


def test_flow_carried_into_a_large_hole_follows_a_smooth_field(monkeypatch):
    """Parallax varies smoothly over a surface: an affine flow field known around a hole
    70 px across is carried in with no more than a normalised convolution's bias
    (|∇f| ≈ 0.022 px/px times the 35 px to the nearest known pixel), the known pixels are
    kept, and blurring the coarse scales on a coarse grid changes the result by under
    0.01 px on average against blurring them at full resolution."""
    from ego2robot.visual.removal import registration

    v, u = np.mgrid[0:160, 0:240].astype(np.float32)
    flow = np.stack([0.02 * u - 0.01 * v + 1.5, 0.015 * v + 0.005 * u - 2.0], axis=-1)
    known = (u - 120) ** 2 + (v - 80) ** 2 > 35**2
    observed = np.where(known[..., None], flow, 0.0).astype(np.float32)
    filled = registration.fill_flow(observed, known)
    assert np.array_equal(filled[known], flow[known])
    assert np.abs(filled - flow)[~known].max() < 0.8
    monkeypatch.setattr(registration, "FLOW_FILL_GRID_SIGMA_PX", float("inf"))  # every scale at full resolution
    exact = registration.fill_flow(observed, known)
    assert np.abs(filled - exact)[~known].mean() < 0.01


def _tiles(shape=(96, 128), period=8) -> np.ndarray:
    """Floor-mat-like texture: dark holes on a red grid, ``period`` px apart."""
    ys, xs = np.mgrid[0 : shape[0], 0 : shape[1]]
    holes = ((ys % period) < period // 2) & ((xs % period) < period // 2)
    image = np.empty((*shape, 3), np.uint8)
    image[:] = (180, 60, 40)
    image[holes] = (60, 20, 15)
    return image


def test_patchmatch_fills_a_never_seen_region_with_the_scene_not_a_smear():
    """The pixels no frame saw, filled from a periodic scene whose region is edged by a band
    of skin the mask missed: PatchMatch puts the scene's texture back (its contrast, none of
    the skin), Telea a smooth fill; nothing beyond the unseen pixels and that band changes,
    and the fill is the same on every call."""
    import cv2

    from ego2robot.visual.removal.spatial import fill_unseen

    scene = _tiles()
    region = np.zeros(scene.shape[:2], bool)
    region[30:70, 40:90] = True
    frame = scene.copy()
    frame[region] = 0  # what the arm left: unknown
    guard = builtin().spatial_guard_px
    element = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * guard + 1, 2 * guard + 1))
    band = (cv2.dilate(region.astype(np.uint8), element) > 0) & ~region  # the guard band
    frame[band] = (225, 180, 150)  # skin just outside the mask
    fills = {}
    for method in ("patchmatch", "telea"):
        s = builtin(spatial_method=method)
        fills[method] = fill_unseen(frame, region, region, s)
        away = ~region & ~band  # the band is refilled too (the caller keeps only the unseen pixels)
        assert np.array_equal(fills[method][away], frame[away])
    patch = fills["patchmatch"][region].astype(float)
    again = fill_unseen(frame, region, region, builtin(spatial_method="patchmatch"))
    assert np.array_equal(again, fills["patchmatch"])
    assert patch.std(axis=0).mean() > 0.6 * scene[region].astype(float).std(axis=0).mean()  # the texture's contrast
    assert fills["telea"][region].astype(float).std(axis=0).mean() < 0.5 * patch.std(axis=0).mean()  # Telea smears
    skin = np.abs(patch - np.array([225, 180, 150])).max(axis=1) < 30
    assert skin.mean() < 0.01  # the guard band is not copied in
    # against the scene it hid (a periodic one, so its patches are all around): 41 / 17 dB here
    assert psnr(fills["patchmatch"], scene, region) > psnr(fills["telea"], scene, region) + 10.0


def test_the_arm_edge_a_source_left_beside_the_unseen_pixels_is_not_spread_inward():
    """Pixels copied from other frames next to the ones no frame saw lay just beside the arm
    in their source, where its edge and motion blur leave skin colour: Telea fills the unseen
    pixels from the scene beyond them (within 6 grey levels of it), not with that skin (as it
    does with the guard off); copied pixels farther away are left as they are."""
    import cv2

    from ego2robot.visual.removal.spatial import fill_unseen

    scene = np.full((96, 128, 3), (120, 118, 120), np.uint8)  # the desk clip's grey wall
    region = np.zeros(scene.shape[:2], bool)
    region[20:80, 40:90] = True
    unseen = np.zeros_like(region)
    unseen[30:80, 52:78] = True  # behind a forearm running to the bottom border
    frame = scene.copy()
    frame[unseen] = 0
    seam = builtin().spatial_seam_px
    element = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    edge = (cv2.dilate(unseen.astype(np.uint8), element) > 0) & ~unseen & region  # 2 px of copied skin
    frame[edge] = (200, 150, 130)
    filled = {g: fill_unseen(frame, unseen, region, builtin(spatial_seam_px=g)) for g in (seam, 0)}
    error = {g: np.abs(f[unseen].astype(int) - scene[unseen]).max(axis=1) for g, f in filled.items()}
    assert np.percentile(error[seam], 95) <= 6
    assert np.percentile(error[0], 95) > 20  # without the seam band the skin is spread inward
    wide = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * seam + 1, 2 * seam + 1))
    copied = region & ~(
        cv2.dilate(unseen.astype(np.uint8), wide) > 0
    )  # beyond the seam band (the caller keeps only unseen pixels)
    assert np.array_equal(filled[seam][copied], frame[copied])


def test_an_unknown_spatial_method_is_named():
    with pytest.raises(ConfigError, match="spatial_method"):
        builtin(spatial_method="smear")


def test_a_spatial_fill_moves_with_the_camera_into_the_next_frames():
    """A camera panning 2 px per frame over a scene, an arm held still in its view (so no
    frame sees behind it): with the carry, each frame's spatial fill is the first frame's,
    shifted with the scene; drawn anew per frame, PatchMatch's fill changes from frame to
    frame."""
    texture = _smooth_texture(3, (96, 160, 3))
    frames = np.stack([texture[:, 2 * t : 2 * t + 128] for t in range(8)])
    masks = np.zeros(frames.shape[:3], bool)
    masks[:, 30:70, 40:90] = True
    frames[masks] = 255
    change = {}
    for carry in (True, False):
        result = inpaint_video(
            frames, masks, builtin(mask_dilation_px=1, spatial_method="patchmatch", spatial_carry=carry)
        )
        assert result.unseen[:, 40:60, 55:75].all()  # behind the arm: never seen
        # frame t's pixel x shows what frame 0 showed at x + 2t
        steps = [
            np.abs(result.frames[t][31:69, 41:80].astype(int) - result.frames[0][31:69, 41 + 2 * t : 80 + 2 * t]).mean()
            for t in range(1, 6)
        ]
        change[carry] = float(np.median(steps))
    assert change[True] < 2.0 < 4 * change[True] < change[False], change
