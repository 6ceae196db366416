"""The measures the benchmarks share (ego2robot.evaluation: image_metrics, residuals,
completion, sheets, workspace), against values computed by hand."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from ego2robot.evaluation import completion, image_metrics, residuals, sheets, workspace

RNG = np.random.default_rng(0)


def _plus_minus(image: np.ndarray, step: int) -> np.ndarray:
    """``image`` + ``step`` and − ``step`` on alternating pixels (a noise of RMS ``step``)."""
    sign = np.where((np.indices(image.shape[:2]).sum(axis=0) % 2 == 0)[..., None], 1, -1)
    return (image.astype(int) + sign * step).astype(np.uint8)


# --------------------------------------------------------------------------- image_metrics


def test_psnr_of_a_known_noise_level():
    a = np.full((8, 10, 3), 100, np.uint8)
    b = _plus_minus(a, 5)  # MSE = 25
    everywhere = np.ones((8, 10), bool)
    assert image_metrics.psnr(a, b, everywhere) == pytest.approx(10 * math.log10(255**2 / 25))  # 34.151 dB
    assert image_metrics.psnr(a, b, everywhere) == pytest.approx(cv2.PSNR(a, b), abs=1e-9)  # OpenCV's, no mask


def test_psnr_only_on_the_pixels_asked_for():
    a = np.full((4, 4, 3), 50, np.uint8)
    b = a.copy()
    b[:2] = 60  # error 10 in the top half
    top = np.zeros((4, 4), bool)
    top[:2] = True
    assert image_metrics.psnr(a, b, top) == pytest.approx(10 * math.log10(255**2 / 100))
    assert image_metrics.psnr(a, b, ~top) == math.inf  # equal there
    assert image_metrics.psnr(a, b, np.zeros((4, 4), bool)) == math.inf  # nothing compared


def test_pooled_psnr_pools_the_squared_errors_not_the_psnrs():
    assert image_metrics.pooled_psnr([np.array([4.0, 4.0]), np.array([16.0])]) == pytest.approx(
        10 * math.log10(255**2 / 8)
    )
    assert math.isnan(image_metrics.pooled_psnr([]))
    assert math.isnan(image_metrics.pooled_psnr([np.zeros(3)]))


def test_ssim_of_identical_images_is_one():
    a = RNG.integers(0, 256, (40, 50, 3), dtype=np.uint8)
    where = np.zeros((40, 50), bool)
    where[10:30, 5:45] = True
    assert image_metrics.ssim(a, a, where) == pytest.approx(1.0)


def test_ssim_of_two_flat_images_is_the_luminance_term():
    # flat images: no variance, so SSIM = (2 μa μb + C1) / (μa² + μb² + C1)
    a, b = np.full((20, 20, 3), 100, np.uint8), np.full((20, 20, 3), 120, np.uint8)
    c1 = (0.01 * 255) ** 2
    expected = (2 * 100 * 120 + c1) / (100**2 + 120**2 + c1)  # 0.9836
    assert image_metrics.ssim(a, b, np.ones((20, 20), bool)) == pytest.approx(expected, abs=1e-9)


def test_ssim_on_a_region_equals_the_whole_image_formula_there():
    a = RNG.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    b = np.clip(a.astype(int) + RNG.integers(-30, 31, a.shape), 0, 255).astype(np.uint8)
    where = np.zeros((48, 64), bool)
    where[20:30, 25:40] = True
    x, y = a.astype(np.float64), b.astype(np.float64)

    def blur(image):
        return cv2.GaussianBlur(image, (11, 11), 1.5, borderType=cv2.BORDER_REFLECT)

    mx, my = blur(x), blur(y)
    vx, vy, cxy = blur(x * x) - mx**2, blur(y * y) - my**2, blur(x * y) - mx * my
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2
    full = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx**2 + my**2 + c1) * (vx + vy + c2))
    value = image_metrics.ssim(a, b, where)
    assert value == pytest.approx(full[where].mean(), abs=1e-9)
    assert 0 < value < 1


def test_mask_iou():
    a, b = np.zeros((4, 4), bool), np.zeros((4, 4), bool)
    assert image_metrics.mask_iou(a, b) == 1.0  # both empty
    a[0, :2] = True  # 2 pixels
    b[0, 1:4] = True  # 3 pixels, 1 shared
    assert image_metrics.mask_iou(a, b) == pytest.approx(1 / 4)


# --------------------------------------------------------------------------- residuals


def test_person_residual_counts_and_ratios():
    size = (10, 40)
    before, after = np.zeros(size, bool), np.zeros(size, bool)
    before[2:4, 2:12] = True  # 20 person pixels
    region = np.zeros(size, bool)
    region[3, 5] = True  # the fill region: one pixel
    after[3, 5 + 10] = True  # 10 px from it: within UNTOUCHED_MARGIN_PX (15), at the fill
    after[3, 5 + 20] = True  # 20 px from it: untouched by removal
    r = residuals.PersonResidual()
    r.add(before, after, region)
    assert (r.original, r.processed, r.untouched_processed) == (20, 2, 1)
    assert r.ratio == pytest.approx(2 / 20) and r.untouched_ratio == pytest.approx(1 / 20)
    assert r.spill_share == 0 and r.rest_ratio == pytest.approx(r.ratio)
    spill = np.ones(size, bool)  # a frame the segmenter calls all person: spill
    r.add(spill, spill)
    assert (r.spill_original, r.spill_processed) == (400, 400)
    assert r.ratio == pytest.approx(402 / 420)
    assert r.spill_share == pytest.approx(400 / 420)
    assert r.rest_ratio == pytest.approx(2 / 20)  # the other frames: unchanged


def test_untouched_margin_is_the_fill_regions_dilation():
    """The margin is the fill's own region growing (an elliptical element of radius 15)."""
    size = (41, 41)
    region = np.zeros(size, bool)
    region[20, 20] = True
    everywhere = np.ones(size, bool)
    r = residuals.PersonResidual()
    r.add(everywhere, everywhere, region)
    element = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (31, 31))  # what near the region is
    assert r.untouched_processed == everywhere.sum() - element.sum()
    assert element.sum() == pytest.approx(math.pi * 15**2, rel=0.05)  # about a disc of 15 px


def test_still_there_within_two_hand_widths():
    hand = np.zeros((21, 2))
    hand[:, 0] = np.linspace(0, 10, 21)  # 10 px wide, centroid (5, 0)
    assert residuals.hand_width(hand) == 10
    assert residuals.still_there([hand], [hand + [15, 0]])  # 15 px ≤ 2 × 10
    assert not residuals.still_there([hand], [hand + [25, 0]])
    assert not residuals.still_there([hand], [])
    assert not residuals.still_there([], [hand])


# --------------------------------------------------------------------------- completion protocol


def test_fitted_shape_is_bottom_centred_and_scaled_to_the_height():
    shape = np.ones((10, 5), bool)
    out = completion.fitted_shape(shape, (40, 20))  # (W, H): scaled ×2 to 20 × 10 px
    ys, xs = np.nonzero(out)
    assert (ys.min(), ys.max()) == (0, 19) and (xs.min(), xs.max()) == (15, 24)


def test_pasted_masks_move_down_and_sideways_only_within_the_amplitude():
    shape = np.zeros((20, 20), bool)
    shape[10:, 8:12] = True  # an arm entering from the bottom edge
    size, amplitude = (40, 20), 0.2
    masks = completion.pasted_masks(shape[None], size, 30, seed=3, amplitude=amplitude)
    again = completion.pasted_masks(shape[None], size, 30, seed=3, amplitude=amplitude)
    assert masks.shape == (30, 20, 40) and np.array_equal(masks, again)  # seeded
    top = completion.fitted_shape(shape, size).nonzero()[0].min()
    for mask in masks:
        ys, xs = np.nonzero(mask)
        assert ys.min() >= top  # never moved up
        assert ys.min() <= top + amplitude * 20 + 1
        assert abs(xs.mean() - 20) <= amplitude * 40 + 1
    path = completion.smooth_path(100, np.random.default_rng(0))
    assert np.abs(path).max() <= 1


def test_evenly_spaced():
    assert sheets.evenly_spaced(list(range(3)), 6) == [0, 1, 2]
    assert sheets.evenly_spaced(list(range(11)), 3) == [0, 5, 10]


# --------------------------------------------------------------------------- workspace


def test_set_params_deep_merges(tmp_path):
    (tmp_path / "params.yaml").write_text("a:\n  b: 1\n  c: 2\nd: [1, 2]\n")
    workspace.set_params(tmp_path, {"a": {"b": 5}, "d": [3]})
    import yaml

    assert yaml.safe_load((tmp_path / "params.yaml").read_text()) == {"a": {"b": 5, "c": 2}, "d": [3]}


def test_parse_overrides():
    assert workspace.parse_overrides([]) == {}
    assert workspace.parse_overrides(["masks.segmenter=sam3", "inpaint.settings.builtin.max_sources=16"]) == {
        "masks": {"segmenter": "sam3"},
        "inpaint": {"settings": {"builtin": {"max_sources": 16}}},
    }


def test_the_test_helpers_are_the_workspace_ones():
    from tests import helpers

    assert helpers.copy_repo is workspace.copy_repo and helpers.set_params is workspace.set_params
    assert helpers.TEST_INPAINT is workspace.TEST_INPAINT and helpers.SHARED_RUN is workspace.SHARED_RUN
    assert helpers.REPO == workspace.REPO
