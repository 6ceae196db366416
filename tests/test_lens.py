"""Lens undistortion (``ego2robot.geometry.lens``) and the video source's ``distortion``
option: every pinhole pixel reads the recorded pixel the lens put its ray on, a straight 3D
edge comes out straight, and a bad option fails in one line naming the key."""

from __future__ import annotations

import copy

import cv2
import numpy as np
import pytest

from ego2robot import config
from ego2robot.errors import ConfigError, ShapeError
from ego2robot.geometry import lens
from ego2robot.geometry.camera import intrinsics_from_fovy, project, scale_intrinsics
from ego2robot.io import video
from ego2robot.sources import video as video_source

SIZE = (320, 180)  # (width, height)
LENSES = {
    "fisheye": [-0.02, 0.01, -0.003, 0.0005],  # a GoPro-like wide lens, Kannala–Brandt
    "radtan": [-0.28, 0.09, 0.001, -0.0005, -0.012],  # strong barrel, Brown–Conrady
}


def _recorded_K(model: str) -> np.ndarray:
    if model == "fisheye":
        return lens.equidistant_intrinsics(*SIZE, 70.0)
    return intrinsics_from_fovy(*SIZE, 70.0)


def _rays(K: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(N, 3) points at z = 1 on the rays of pinhole pixels ``uv`` through ``K``."""
    homogeneous = np.column_stack([uv, np.ones(len(uv))])
    return homogeneous @ np.linalg.inv(K).T


@pytest.mark.parametrize("model", sorted(LENSES))
@pytest.mark.parametrize("balance", [0.0, 1.0])
def test_each_pinhole_pixel_reads_where_the_lens_put_its_ray(model, balance):
    K = _recorded_K(model)
    und = lens.undistortion(K, model, LENSES[model], SIZE, balance)
    rng = np.random.default_rng(0)
    uv = rng.uniform([0, 0], [SIZE[0] - 1, SIZE[1] - 1], (200, 2))
    expected = lens.distort_points(_rays(und.K, uv), K, model, LENSES[model])
    col, row = np.round(uv).astype(int).T
    got = np.column_stack([und.map_x[row, col], und.map_y[row, col]])
    expected_at_centres = lens.distort_points(
        _rays(und.K, np.column_stack([col, row]).astype(float)), K, model, LENSES[model]
    )
    assert np.abs(got - expected_at_centres).max() < 0.05, "maps disagree with the lens model"
    assert np.isfinite(expected).all()


@pytest.mark.parametrize("model", sorted(LENSES))
def test_balance_zero_leaves_no_empty_pixels_and_one_keeps_the_corners(model):
    K = _recorded_K(model)
    frame = np.full((SIZE[1], SIZE[0], 3), 200, np.uint8)
    cropped = lens.undistortion(K, model, LENSES[model], SIZE, 0.0)
    inside = (
        (cropped.map_x >= 0) & (cropped.map_x <= SIZE[0] - 1) & (cropped.map_y >= 0) & (cropped.map_y <= SIZE[1] - 1)
    )
    assert inside.mean() > 0.995, "balance 0 must read recorded pixels (almost) everywhere"
    assert (cropped.apply(frame)[2:-2, 2:-2] > 0).all()
    kept = lens.undistortion(K, model, LENSES[model], SIZE, 1.0)
    # every recorded border pixel lands inside the balance-1 pinhole image
    border = np.array([[0, 0], [SIZE[0] - 1, 0], [0, SIZE[1] - 1], [SIZE[0] - 1, SIZE[1] - 1], [SIZE[0] / 2, 0]], float)
    if model == "fisheye":
        normalised = cv2.fisheye.undistortPoints(border.reshape(-1, 1, 2), K, np.asarray(LENSES[model])).reshape(-1, 2)
    else:
        normalised = cv2.undistortPoints(border.reshape(-1, 1, 2), K, np.asarray(LENSES[model])).reshape(-1, 2)
    pinhole = project(np.column_stack([normalised, np.ones(len(normalised))]), kept.K)
    assert (pinhole >= -1.5).all() and (pinhole[:, 0] <= SIZE[0] + 0.5).all() and (pinhole[:, 1] <= SIZE[1] + 0.5).all()


def _edge_frame(K: np.ndarray, model: str) -> np.ndarray:
    """A recorded frame of a straight bright 3D edge (a bar at y = 0.25 m, z = 1 m) through the lens."""
    xs = np.linspace(-2.0, 2.0, 4000)
    points = np.column_stack([xs, np.full_like(xs, 0.25), np.ones_like(xs)])
    uv = lens.distort_points(points, K, model, LENSES[model])
    frame = np.zeros((SIZE[1], SIZE[0], 3), np.uint8)
    cv2.polylines(frame, [np.round(uv * 16).astype(np.int32)], False, (255, 255, 255), 2, cv2.LINE_AA, shift=4)
    return frame


@pytest.mark.parametrize("model", sorted(LENSES))
def test_a_straight_edge_comes_out_straight(model):
    K = _recorded_K(model)
    frame = _edge_frame(K, model)
    rows_recorded = _edge_rows(frame)
    und = lens.undistortion(K, model, LENSES[model], SIZE, 0.0)
    rows = _edge_rows(und.apply(frame))
    assert np.ptp(rows_recorded) > 4.0, "the lens should bend the edge in the recorded frame"
    assert np.ptp(rows) < 1.0, f"undistorted edge rows span {np.ptp(rows):.2f} px"
    assert abs(np.median(rows) - (und.K[1, 1] * 0.25 + und.K[1, 2])) < 1.0


def _edge_rows(frame: np.ndarray) -> np.ndarray:
    """The intensity-weighted row of the edge in each column that sees it (the middle 80 %)."""
    grey = frame[..., 0].astype(float)
    columns = np.arange(int(0.1 * SIZE[0]), int(0.9 * SIZE[0]))
    weights = grey[:, columns]
    seen = weights.sum(0) > 0
    rows = (weights * np.arange(SIZE[1])[:, None]).sum(0)[seen] / weights.sum(0)[seen]
    return rows


def test_bad_coefficients_are_shape_errors():
    K = _recorded_K("fisheye")
    with pytest.raises(ShapeError, match=r"fisheye distortion coeffs: expected shape \(4,\)"):
        lens.undistortion(K, "fisheye", [0.1, 0.2], SIZE)
    with pytest.raises(ShapeError, match="radtan distortion coeffs"):
        lens.undistortion(K, "radtan", [0.1, 0.2, 0.0], SIZE)
    with pytest.raises(ValueError, match="balance"):
        lens.undistortion(K, "fisheye", [0, 0, 0, 0], SIZE, 2.0)


def test_video_source_undistorts_its_frames_and_records_the_pinhole_K(tmp_path):
    folder = tmp_path / "videos"
    folder.mkdir()
    K_recorded = lens.equidistant_intrinsics(SIZE[0] * 2, SIZE[1] * 2, 70.0)
    frames = [_edge_frame(lens.equidistant_intrinsics(*SIZE, 70.0), "fisheye")] * 3
    video.write_video(folder / "clip.mp4", [cv2.resize(f, (SIZE[0] * 2, SIZE[1] * 2)) for f in frames], 10.0)
    fx, cx, cy = K_recorded[0, 0], K_recorded[0, 2], K_recorded[1, 2]
    cfg = {
        "adapter": "video",
        "path": str(folder),
        "max_side_px": SIZE[0],
        "intrinsics": {"fx": fx, "fy": fx, "cx": cx, "cy": cy},
        "distortion": {"model": "fisheye", "coeffs": LENSES["fisheye"], "balance": 0.0},
    }
    stream = video_source.open_video(cfg, folder / "clip.mp4", 60.0, "cam")
    expected = lens.undistortion(scale_intrinsics(K_recorded, 0.5), "fisheye", LENSES["fisheye"], SIZE, 0.0)
    assert stream.size == SIZE and np.allclose(stream.K, expected.K)
    first = next(stream.frames())
    assert first.shape == (SIZE[1], SIZE[0], 3)
    assert np.ptp(_edge_rows(first)) < 1.5, "the source's frames are the undistorted ones"

    # uncalibrated wide-angle camera: {model: fisheye} alone = the ideal equidistant lens at default_fovy_deg
    plain = {k: v for k, v in cfg.items() if k != "intrinsics"} | {"distortion": {"model": "fisheye"}}
    stream = video_source.open_video(plain, folder / "clip.mp4", 70.0, "cam")
    ideal = lens.undistortion(lens.equidistant_intrinsics(*SIZE, 70.0), "fisheye", np.zeros(4), SIZE, 0.0)
    assert np.allclose(stream.K, ideal.K)

    bad = cfg | {"distortion": {"model": "fisheye", "coeffs": [0.1]}}
    with pytest.raises(ConfigError, match=r"^params.yaml: sources.cam.distortion: fisheye distortion coeffs"):
        video_source.open_video(bad, folder / "clip.mp4", 60.0, "cam")


def test_schema_takes_a_distortion_only_on_video_sources():
    params = config.load_params()
    good = copy.deepcopy(params)
    good["sources"]["my_videos"]["distortion"] = {"model": "radtan", "coeffs": [0.1, 0.0, 0.0, 0.0], "balance": 0.5}
    config.validate(good)
    for source, value in (("my_videos", {"model": "pinhole"}), ("synthetic", {"model": "fisheye"})):
        bad = copy.deepcopy(params)
        bad["sources"][source]["distortion"] = value
        with pytest.raises(ConfigError):
            config.validate(bad)


def test_a_border_past_the_invertible_radius_still_gives_maps():
    """A barrel lens so strong (k1 = −0.9 at 100°) that no recorded border pixel has a ray
    the polynomial maps back onto it: the keep-everything bound falls back to a wide view,
    and balance 0 still reads recorded pixels everywhere."""
    K = intrinsics_from_fovy(*SIZE, 100.0)
    coeffs = [-0.9, 0.0, 0.0, 0.0]
    kept = lens.undistortion(K, "radtan", coeffs, SIZE, 1.0)
    assert np.isfinite(kept.K).all() and np.isfinite(kept.map_x).all()
    cropped = lens.undistortion(K, "radtan", coeffs, SIZE, 0.0)
    inside = (
        (cropped.map_x >= -0.5)
        & (cropped.map_x <= SIZE[0] - 0.5)
        & (cropped.map_y >= -0.5)
        & (cropped.map_y <= SIZE[1] - 0.5)
    )
    assert inside.all()
