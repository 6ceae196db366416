"""Curation rules (App. A.5): every L1 rule, the stability erosion at its boundaries, the L2
range and sudden-change filters, the episode ratio at 59 % / 61 %, and the L3 reply parser."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from ego2robot.action.state_action import StateAction, state_action
from ego2robot.config import load_params
from ego2robot.curation import l1, l2, l3
from ego2robot.curation.stage import EpisodeInput, curate, report, report_markdown
from ego2robot.vlm.client import AnswerRejected

PARAMS = load_params()
CURATION = PARAMS["curation"]
L1 = CURATION["l1"]


def facts(n: int, hands=("right",), **overrides) -> dict[str, np.ndarray]:
    """frames.parquet columns of an episode where every frame is fine."""
    out = {
        "frame": np.arange(n),
        "visible_pixels": np.full(n, 500),
        "robot_mask_fraction": np.full(n, 0.1),
        "self_contacts": np.zeros(n, int),
        "cross_arm_contacts": np.zeros(n, int),
        "person_fraction": np.zeros(n),
    }
    for hand in ("left", "right"):
        out[f"detected_{hand}"] = np.full(n, hand in hands)
        out[f"tracking_error_{hand}_m"] = np.full(n, 0.01 if hand in hands else np.nan)
        out[f"interpolated_{hand}"] = np.zeros(n, bool)
    out.update(overrides)
    return out


def with_frames(column: np.ndarray, frames, value) -> np.ndarray:
    column = column.copy()
    column[list(frames)] = value
    return column


# --- L1 ------------------------------------------------------------------------------------

FPS = 30.0  # ⌊0.3 · 30⌋ = 9 frames minimum run


@pytest.mark.parametrize(
    "column, value, reason",
    [
        ("detected_right", False, l1.NO_HAND),
        ("tracking_error_right_m", 0.05, l1.IK_ERROR),  # "< 0.05 m": 0.05 itself fails
        ("tracking_error_right_m", np.nan, l1.IK_ERROR),  # detected but no arm reached it
        ("visible_pixels", 0, l1.NOT_VISIBLE),
        ("self_contacts", 1, l1.SELF_COLLISION),
        ("cross_arm_contacts", 2, l1.CROSS_ARM),
        ("robot_mask_fraction", 0.71, l1.MASK_TOO_LARGE),
        ("person_fraction", L1["max_person_fraction"] + 1e-3, l1.PERSON_VISIBLE),
    ],
)
def test_each_l1_rule_invalidates_its_frames_with_its_reason(column, value, reason):
    base = facts(60)
    f = facts(60, **{column: with_frames(base[column], range(20, 30), value)})
    flags = l1.l1_flags(f, ["right"], FPS, L1)
    assert not flags.valid[20:30].any() and flags.valid[:20].all() and flags.valid[30:].all()
    assert flags.reasons[reason][20:30].all() and not flags.reasons[reason][:20].any()
    assert reason in flags.reason_lists()[25]


def test_frames_a_short_gap_interpolates_count_as_detected():
    """Runs of 4 tracked frames 3 frames apart (Path B on a head camera): A.1 interpolates the
    gaps, so with small_gaps_detected the episode is one valid run; without, every frame is
    either no_hand or eroded as a fragment shorter than ⌊0.3 fps⌋."""
    n = 42
    tracked = np.zeros(n, bool)
    for start in range(0, n, 7):
        tracked[start : start + 4] = True
    interpolated = ~tracked
    interpolated[-3:] = False  # a gap at the end is large (no detection after it): never interpolated
    f = facts(n, detected_right=tracked, interpolated_right=interpolated)
    flags = l1.l1_flags(f, ["right"], FPS, L1 | {"small_gaps_detected": True})
    assert flags.valid[:-3].all() and not flags.valid[-3:].any()
    assert flags.reasons[l1.NO_HAND][-3:].all() and not flags.reasons[l1.NO_HAND][:-3].any()
    strict = l1.l1_flags(f, ["right"], FPS, L1 | {"small_gaps_detected": False})
    assert not strict.valid.any()
    assert strict.reasons[l1.NO_HAND][~tracked].all() and strict.reasons[l1.UNSTABLE][tracked].all()


@pytest.mark.parametrize(
    "column, value",
    [
        ("tracking_error_right_m", 0.0499),
        ("cross_arm_contacts", 1),
        ("robot_mask_fraction", 0.70),
        ("visible_pixels", 1),
        ("person_fraction", L1["max_person_fraction"]),
    ],
)
def test_l1_thresholds_are_exclusive_where_the_paper_says(column, value):
    base = facts(40)
    flags = l1.l1_flags(facts(40, **{column: with_frames(base[column], range(10, 20), value)}), ["right"], FPS, L1)
    assert flags.valid.all()


def test_self_collision_rule_can_be_switched_off():
    base = facts(40)
    params = {**L1, "reject_self_collision": False}
    flags = l1.l1_flags(
        facts(40, self_contacts=with_frames(base["self_contacts"], range(5, 15), 3)), ["right"], FPS, params
    )
    assert flags.valid.all()


def test_person_visible_check_can_be_switched_off_and_then_needs_no_column():
    base = facts(40)
    seen = facts(40, person_fraction=with_frames(base["person_fraction"], range(5, 15), 0.5))
    assert not l1.l1_flags(seen, ["right"], FPS, L1).valid[5:15].any()
    params = {**L1, "check_person_visible": False}
    assert l1.l1_flags(seen, ["right"], FPS, params).valid.all()
    del seen["person_fraction"]  # frames.parquet of a render stage older than the check
    assert l1.l1_flags(seen, ["right"], FPS, params).valid.all()


def test_bimanual_frame_needs_both_hands():
    base = facts(40, hands=("left", "right"))
    f = facts(40, hands=("left", "right"), detected_left=with_frames(base["detected_left"], range(0, 10), False))
    flags = l1.l1_flags(f, ["left", "right"], FPS, L1)
    assert not flags.valid[:10].any() and flags.valid[10:].all()


def test_min_run_is_floor_of_0_3_fps():
    assert l1.min_run_frames(0.3, 30) == 9 and l1.min_run_frames(0.3, 15) == 4 and l1.min_run_frames(0.3, 10) == 3


@pytest.mark.parametrize("length, eroded", [(8, True), (9, False)])
def test_erosion_at_its_boundary_between_invalid_regions(length, eroded):
    valid = np.zeros(40, bool)
    valid[10 : 10 + length] = True
    out = l1.erode_short_runs(valid, 9)
    assert out[10 : 10 + length].all() == eroded and not out[:10].any()


@pytest.mark.parametrize("where", ["start", "end"])
def test_erosion_treats_episode_edges_as_boundaries(where):
    valid = np.zeros(30, bool)
    sl = slice(0, 8) if where == "start" else slice(22, 30)
    valid[sl] = True
    assert l1.erode_short_runs(valid, 9)[sl].all()


def test_erosion_keeps_an_episode_that_is_one_short_run():
    assert not l1.erode_short_runs(np.ones(5, bool), 9).any()


def test_erosion_inside_l1_flags_records_its_reason():
    base = facts(60)
    bad = with_frames(
        base["visible_pixels"], list(range(10, 20)) + list(range(28, 40)), 0
    )  # valid run 20..27 (8 frames)
    flags = l1.l1_flags(facts(60, visible_pixels=bad), ["right"], FPS, L1)
    assert not flags.valid[20:28].any() and flags.reasons[l1.UNSTABLE][20:28].all()
    assert flags.valid[40:].all() and flags.valid[:10].all()


# --- L2 ------------------------------------------------------------------------------------


def test_quantile_bounds_and_range_flags():
    rng = np.random.default_rng(0)
    values = rng.normal(size=(2000, 2))
    values[5, 0] = 100.0
    lo, hi = l2.quantile_bounds(values, (0.01, 0.99), 3.0)
    q1, q99 = np.quantile(values[:, 1], [0.01, 0.99])
    assert np.isclose(lo[1], q1 - 3 * (q99 - q1)) and np.isclose(hi[1], q99 + 3 * (q99 - q1))
    flagged = l2.out_of_range(values, lo, hi)
    assert flagged[5] and flagged.sum() == 1


def test_range_bounds_ignore_nan_and_empty_dimensions():
    values = np.array([[1.0, np.nan], [2.0, np.nan], [np.nan, np.nan]])
    lo, hi = l2.quantile_bounds(values, (0.01, 0.99), 3.0)
    assert np.isinf(lo[1]) and np.isinf(hi[1]) and not l2.out_of_range(values, lo, hi).any()


def test_change_signals_are_the_documented_differences():
    x = np.array([0.0, 1.0, 4.0, 9.0, 16.0, 25.0])[:, None]  # t²: acceleration 2, jerk 0
    assert np.allclose(l2.change_signal(x, "acceleration", 9)[2:, 0], 2.0)
    assert np.allclose(l2.change_signal(x, "jerk", 9)[3:, 0], 0.0)
    assert np.isnan(l2.change_signal(x, "jerk", 9)[:3]).all()
    spike = np.zeros((21, 1))
    spike[10] = 5.0
    residual = l2.change_signal(spike, "residual", 9)
    assert residual[10, 0] == 5.0 and np.allclose(np.delete(residual[:, 0], 10), 0.0)


@pytest.mark.parametrize("length", [1, 2, 5, 8])
def test_change_signals_of_episodes_shorter_than_the_window(length):
    x = np.arange(float(length))[:, None]
    for signal in ("residual", "acceleration", "jerk"):
        out = l2.change_signal(x, signal, 9)
        assert out.shape == x.shape
    assert np.isfinite(l2.change_signal(x, "residual", 9)).all()  # no invalid frame in any window


def test_change_signals_do_not_bridge_invalid_frames():
    x = np.arange(20.0)[:, None]
    x[10] = np.nan
    acc = l2.change_signal(x, "acceleration", 9)
    assert np.isnan(acc[10:13]).all() and np.isfinite(acc[13:]).all()
    assert np.isnan(l2.change_signal(x, "residual", 5)[8:13]).all()


def test_sudden_change_threshold_is_factor_times_quantile_with_a_floor():
    signal = [np.linspace(-1, 1, 1001)[:, None]]
    t = l2.change_thresholds(signal, np.array([1.0]), 0.995, 2.0)
    assert np.isclose(t[0], 2.0 * np.quantile(np.abs(signal[0]), 0.995))
    flat = [np.zeros((100, 1))]
    assert l2.change_thresholds(flat, np.array([0.5]), 0.995, 2.0)[0] == pytest.approx(0.005)


# --- dataset curation: L2 flags and the episode ratio ------------------------------------------


def smooth_motion(n: int, seed: int, glitch: int | None = None) -> StateAction:
    """A slow right-arm reach in front of a static camera (optionally a 20 cm glitch frame)."""
    t = np.arange(n) / 30.0
    tcp = np.full((n, 2, 4, 4), np.nan)
    tcp[:, 1] = np.eye(4)
    phase = seed * 0.3
    tcp[:, 1, 0, 3] = 0.1 * np.sin(t + phase)
    tcp[:, 1, 1, 3] = 0.05 * np.cos(0.7 * t + phase)
    tcp[:, 1, 2, 3] = 0.5 + 0.02 * t
    if glitch is not None:
        tcp[glitch, 1, 0, 3] += 0.2
    width = np.stack([np.full(n, np.nan), 0.04 + 0.01 * np.sin(t)], axis=1)
    return state_action(tcp, width, np.repeat(np.eye(4)[None], n, axis=0))


def test_l2_flags_a_glitch_frame_in_an_otherwise_smooth_dataset():
    inputs = [
        EpisodeInput(f"e{k}", 30.0, ["right"], facts(120), smooth_motion(120, k, glitch=60 if k == 2 else None))
        for k in range(6)
    ]
    cur = curate(inputs, CURATION)
    glitched = cur.episodes[2].flags
    assert not glitched.valid[60]
    assert glitched.reasons[l2.OUT_OF_RANGE][59:61].any() and glitched.reasons[l2.SUDDEN_CHANGE][60]
    for e in cur.episodes[:2] + cur.episodes[3:]:
        assert e.flags.valid.all(), e.episode
    assert all(e.kept for e in cur.episodes)


@pytest.mark.parametrize("invalid_frames, kept", [(61, False), (59, True), (60, True)])
def test_episode_invalid_ratio_over_60_percent_is_discarded(invalid_frames, kept):
    n = 100
    base = facts(n)
    target = facts(n, detected_right=with_frames(base["detected_right"], range(invalid_frames), False))
    inputs = [EpisodeInput("target", 30.0, ["right"], target, smooth_motion(n, 0))]
    inputs += [EpisodeInput(f"ok{k}", 30.0, ["right"], facts(n), smooth_motion(n, k + 1)) for k in range(3)]
    params = copy.deepcopy(CURATION)
    params["l2"]["sudden_change"]["enabled"] = False  # isolate the ratio rule
    cur = curate(inputs, params)
    target_cur = cur.episodes[0]
    assert target_cur.invalid_ratio == pytest.approx(invalid_frames / n)
    assert target_cur.kept == kept
    assert ("invalid_ratio" in target_cur.reasons) == (not kept)
    rep = report(cur)
    assert rep["episodes"]["kept"] == 3 + kept
    assert rep["frames"]["by_reason"][l1.NO_HAND] == invalid_frames


def test_l3_inconsistent_episode_is_discarded_and_unaudited_is_reported():
    inputs = [
        EpisodeInput(
            "a", 30.0, ["right"], facts(60), smooth_motion(60, 0), {"status": l3.INCONSISTENT, "confidence": 0.9}
        ),
        EpisodeInput("b", 30.0, ["right"], facts(60), smooth_motion(60, 1)),
    ]
    cur = curate(inputs, CURATION)
    assert not cur.episodes[0].kept and cur.episodes[0].reasons == [l3.L3_INCONSISTENT]
    assert cur.episodes[1].kept
    rep = report(cur)
    assert rep["episodes"]["l3_status"] == {l3.INCONSISTENT: 1, l3.UNAUDITED: 1}
    assert rep["frames"]["kept"] == 60 and rep["frames"]["removed_by_level"]["episode"] == 60


# --- L3 reply parsing and sampling -----------------------------------------------------------


@pytest.mark.parametrize(
    "reply, expected",
    [
        ('{"is_consistent": true, "confidence": 0.8, "reasoning": "ok"}', (True, 0.8)),
        (
            'Sure!\n```json\n{"is_consistent": false, "confidence": "0.9", "reasoning": "wrong object",}\n```',
            (False, 0.9),
        ),
        ('{"is_consistent": "yes", "confidence": "85%"}', (True, 0.85)),
        ('The answer: {"is_consistent": "False", "confidence": 70, "reasoning": "x"} thanks', (False, 0.7)),
    ],
)
def test_parse_audit_is_lenient(reply, expected):
    answer = l3.parse_audit(reply)
    assert (answer["is_consistent"], answer["confidence"]) == pytest.approx(expected)


@pytest.mark.parametrize(
    "reply",
    [
        "I think it matches.",
        '{"confidence": 0.5}',
        '{"is_consistent": "maybe"}',
        '{"is_consistent": true, "confidence": 3000}',
    ],
)
def test_parse_audit_rejects_garbage(reply):
    with pytest.raises(AnswerRejected):
        l3.parse_audit(reply)


def test_l3_samples_at_4_fps():
    idx = l3.sample_indices(num_frames=120, fps=15.0, sample_fps=CURATION["l3"]["sample_fps"])
    assert len(idx) == 32 and np.all(np.diff(idx) >= 3) and idx[0] == 0 and idx[-1] < 120


def test_l3_without_endpoint_is_unaudited(tmp_path):
    l3_params = {**CURATION["l3"], "enabled": True}
    record = l3.audit_video(tmp_path / "none.mp4", "pick", 15.0, 10, l3_params, {**PARAMS["vlm"], "endpoint": None})
    assert record["status"] == l3.UNAUDITED and "endpoint" in record["why"]


def test_l3_prompt_is_the_papers_verbatim():
    prompt = l3.audit_prompt(CURATION["l3"]["prompt"], "put the cup on the plate")
    assert "Task Description: put the cup on the plate\n" in prompt
    assert prompt.startswith("You are evaluating whether a manipulation video matches its text description.\n")
    assert prompt.rstrip().endswith(
        'Respond in JSON: {"is_consistent": true/false, "confidence": 0.0-1.0, "reasoning": "..."}'
    )


def test_person_visible_frames_are_counted_in_the_report_and_unmeasured_frames_pass():
    n = 60
    seen = facts(n, person_fraction=with_frames(np.zeros(n), range(20, 30), 0.5))
    unmeasured = facts(n, person_fraction=np.full(n, np.nan))  # a source of curation.person_visible.skip_sources
    params = copy.deepcopy(CURATION)
    params["l2"]["sudden_change"]["enabled"] = False
    inputs = [
        EpisodeInput("real", 30.0, ["right"], seen, smooth_motion(n, 0)),
        EpisodeInput("synth", 30.0, ["right"], unmeasured, smooth_motion(n, 1)),
    ]
    cur = curate(inputs, params)
    assert not cur.episodes[0].flags.valid[20:30].any() and cur.episodes[1].flags.valid.all()
    rep = report(cur)
    assert rep["frames"]["by_reason"][l1.PERSON_VISIBLE] == 10 and rep["frames"]["removed_by_level"]["L1"] == 10
    assert f"| {l1.PERSON_VISIBLE} | 10 |" in report_markdown("x", rep)


def test_each_switch_names_the_later_columns_l1_reads():
    from ego2robot.curation.l1 import L1Settings
    from ego2robot.curation.stage import LATER_COLUMN_SWITCHES, needed_columns
    from ego2robot.io.tables import RENDER_FRAMES_LATER
    from tests.shipped_settings import shipped_settings

    assert set(LATER_COLUMN_SWITCHES) == set(RENDER_FRAMES_LATER)
    gaps = ("interpolated_left", "interpolated_right")
    for person in (True, False):
        for small in (True, False):
            got = needed_columns(shipped_settings(L1Settings, check_person_visible=person, small_gaps_detected=small))
            assert got == ("person_fraction",) * person + gaps * small
