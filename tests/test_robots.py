"""The 15 morphologies: Table 3 facts measured on the models, the TCP frame, and IK."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ego2robot import config
from ego2robot.robots import facts, ik, mjcf, registry

ALL15 = config.load_params()["robots"]["sets"]["all15"]
IK_SETTINGS = ik.IKSettings.from_params(config.load_params()["ik"])


@pytest.fixture(scope="module", params=ALL15)
def robot(request) -> registry.Robot:
    return registry.load_robot(request.param)


def test_committed_mjcf_matches_its_yaml(robot):
    assert robot.path.read_text() == mjcf.build_mjcf(robot.facts), "run `ego2robot build-robots`"


def test_dof_exact(robot):
    for arm in robot.arms:
        assert len(arm.joints) == robot.facts["dof"]
        assert robot.model.jnt_type[[robot.model.joint(j).id for j in arm.joints]].tolist() == [3] * robot.facts["dof"]
    assert len(robot.arms) == robot.facts["arms"]


def test_reach_within_3_percent_of_table(robot):
    reach = facts.measured_reach(robot)
    assert abs(reach / robot.facts["reach_m"] - 1) <= 0.03, f"measured {reach:.3f} m"


def test_stroke_within_2_mm(robot):
    lo, hi = (s / 1000.0 for s in robot.facts["gripper"]["stroke_mm"])
    for arm in range(len(robot.arms)):
        for width in np.linspace(lo, hi, 5):  # the gap equals the commanded width over the stroke
            assert abs(facts.pad_gap(robot, width, arm) - width) <= 0.002


def test_home_within_limits_and_collision_free(robot):
    for arm in robot.arms:
        assert (arm.lower <= arm.home).all() and (arm.home <= arm.upper).all()
    assert facts.self_contacts(robot, robot.home_qpos()) == []


def test_tcp_frame_is_the_grasp_frame(robot):
    """tcp sits midway between the pads; its z is the jaw travel, x points out of the palm."""
    data = mujoco.MjData(robot.model)
    q = robot.home_qpos()
    for index, arm in enumerate(robot.arms):
        robot.set_width(q, 0.03, index)
        data.qpos[:] = q
        mujoco.mj_kinematics(robot.model, data)
        site = data.site(arm.tcp)
        R = site.xmat.reshape(3, 3)
        left = data.geom(f"{arm.prefix}pad_left").xpos
        right = data.geom(f"{arm.prefix}pad_right").xpos
        np.testing.assert_allclose(0.5 * (left + right), site.xpos, atol=1e-9)
        np.testing.assert_allclose((left - right) / np.linalg.norm(left - right), R[:, 2], atol=1e-9)
        palm = data.geom(f"{arm.prefix}palm").xpos
        assert (site.xpos - palm) @ R[:, 0] > 0.01
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)


def _random_q(robot, rng):
    q = robot.home_qpos()
    for arm in robot.arms:
        q[arm.qpos] = rng.uniform(
            np.where(arm.continuous, -np.pi, arm.lower), np.where(arm.continuous, np.pi, arm.upper)
        )
    return q


def _reach_rate(robot, groups, rng, trials=40):
    reached = total = 0
    for arms in groups:
        solver = ik.TcpIK(robot, IK_SETTINGS, arms=arms)
        for _ in range(trials):
            targets = ik.forward_tcp(robot, _random_q(robot, rng), arms)
            result, used = ik.solve_with_restarts(solver, targets, robot.home_qpos(), 500, rng)
            assert used <= 500
            reached += bool(result.position_error.max() < 1e-3 and result.orientation_error.max() < 0.01)
            total += 1
    return reached / total


def test_ik_reaches_fk_targets_from_home(robot):
    """A target is one TCP pose, sampled by FK from a random in-limit configuration; each
    arm is solved from home with restarts, 500 iterations in total at most."""
    rate = _reach_rate(robot, [[i] for i in range(len(robot.arms))], np.random.default_rng(0))
    assert rate >= 0.95


@pytest.mark.parametrize("name", [n for n in ALL15 if config.robot_facts(n)["arms"] == 2])
def test_ik_two_arms_jointly(name):
    """Both TCPs of a two-arm model at once, in one 500-iteration budget (restarts re-seed
    only the arm that has not converged); both must converge together."""
    robot = registry.load_robot(name)
    assert _reach_rate(robot, [list(range(len(robot.arms)))], np.random.default_rng(0)) >= 0.90


def test_ik_tracks_nearby_targets_within_20_iterations(robot):
    solver = ik.TcpIK(robot, IK_SETTINGS)
    rng = np.random.default_rng(1)
    q = robot.home_qpos()
    ok = steps = 0
    while steps < 150:
        nxt = q.copy()
        for arm in robot.arms:  # a reachable target near the current pose
            nxt[arm.qpos] = np.clip(
                q[arm.qpos] + rng.normal(0, 0.05, len(arm.qpos)), arm.lower + 0.05, arm.upper - 0.05
            )
        before, after = ik.forward_tcp(robot, q), ik.forward_tcp(robot, nxt)
        if any(
            np.linalg.norm(a[:3, 3] - b[:3, 3]) > 0.05 or ik.rotation_angle(a[:3, :3], b[:3, :3]) > np.deg2rad(10)
            for a, b in zip(before, after)
        ):
            continue
        result = solver.solve(after, q, 20)
        ok += bool(result.position_error.max() < 1e-3 and result.orientation_error.max() < 0.01)
        steps += 1
        q = result.qpos
    assert ok / steps >= 0.99


def test_joint_angles_stay_in_limits_over_a_long_tracking_run(robot):
    """1,000 frames: a circle plus a roll of ±1.5 rad about the approach axis, with the
    gripper opening and closing, tracked with ``ik.track`` (warm start, 20 iterations)."""
    solver = ik.TcpIK(robot, IK_SETTINGS)
    start = ik.forward_tcp(robot, robot.home_qpos())
    t = np.linspace(0, 8 * np.pi, 1000)
    targets = np.empty((1000, len(robot.arms), 4, 4))
    for k in range(1000):
        for a, T0 in enumerate(start):
            T = T0.copy()
            T[:3, 3] += 0.06 * np.array([np.cos(t[k]) - 1, np.sin(t[k]), 0.3 * np.sin(0.5 * t[k])])
            angle = 1.5 * np.sin(t[k] / 4)
            c, s = np.cos(angle), np.sin(angle)
            T[:3, :3] = T0[:3, :3] @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
            targets[k, a] = T
    lo, hi = (s / 1000 for s in robot.facts["gripper"]["stroke_mm"])
    widths = np.repeat((lo + (hi - lo) * (0.5 + 0.5 * np.sin(t)))[:, None], len(robot.arms), axis=1)
    result = ik.track(solver, targets, widths)
    for a, arm in enumerate(robot.arms):
        angles = result.qpos[:, arm.qpos]
        assert (angles >= arm.lower - 1e-9).all() and (angles <= arm.upper + 1e-9).all()
        assert (np.abs(angles[:, arm.continuous]) <= np.pi + 1e-9).all()
        gaps = [facts.pad_gap(robot, w, a) for w in widths[::100, a]]
        np.testing.assert_allclose(gaps, widths[::100, a], atol=0.002)
    assert result.position_error.shape == (1000, len(robot.arms)) and result.self_collision.dtype == bool
    assert np.median(result.position_error) < 1e-3


def test_menagerie_style_model_gets_the_same_tcp(tmp_path, monkeypatch):
    """A model without a tcp site (as Menagerie ships them) gets one re-derived at the pad
    midpoint; on our own Panda with its site removed, that reproduces the built-in tcp."""
    import re

    from ego2robot.robots import menagerie

    builtin = registry.load_robot("panda")
    target = tmp_path / "franka_emika_panda" / "panda.xml"
    target.parent.mkdir(parents=True)
    target.write_text(re.sub(r"<site name=\"tcp\"[^>]*/>", "", builtin.path.read_text()))
    monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path))
    loaded = registry.load_robot("panda", prefer="menagerie")
    assert loaded.source == "menagerie" and menagerie.menagerie_path("ur5e") is None
    q = builtin.home_qpos()
    for a, b in zip(ik.forward_tcp(builtin, q), ik.forward_tcp(loaded, q)):
        np.testing.assert_allclose(a, b, atol=1e-9)
    lo, hi = (s / 1000 for s in loaded.facts["gripper"]["stroke_mm"])
    for width in (lo, 0.5 * (lo + hi), hi):
        assert abs(facts.pad_gap(loaded, width) - width) <= 0.002
    assert abs(facts.measured_reach(loaded) / loaded.facts["reach_m"] - 1) <= 0.03
    monkeypatch.delenv("MENAGERIE_ROOT")
    assert registry.load_robot("panda", prefer="menagerie").source == "builtin"


def test_gallery_shows_every_robot(tmp_path):
    from ego2robot.robots import gallery

    tiles = [gallery.render_home(registry.load_robot(name), 96, 96) for name in ALL15]
    background = np.array([246, 246, 244])
    for name, tile in zip(ALL15, tiles):
        drawn = (np.abs(tile.astype(int) - background).sum(axis=-1) > 30).mean()
        assert 0.03 < drawn < 0.8, f"{name}: {drawn:.1%} of the tile drawn"
    assert len({tile.tobytes() for tile in tiles}) == len(ALL15)
    out = gallery.gallery(ALL15[:2], tmp_path / "g.png", columns=2, tile=64)
    assert out.is_file()


def test_contacts_tell_self_collision_from_cross_arm():
    rng = np.random.default_rng(5)
    aloha = registry.load_robot("aloha_agilex")
    assert ik.contacts(aloha, aloha.home_qpos()) == (0, 0)
    q = aloha.home_qpos()
    left, right = aloha.arms
    q[left.qpos[:3]] = np.deg2rad([-90, 90, 45])  # both arms reach into the gap between them
    q[right.qpos[:3]] = np.deg2rad([90, 90, 45])
    same, cross = ik.contacts(aloha, q)
    assert cross > 0
    panda = registry.load_robot("panda")
    folded = [ik.contacts(panda, _random_q(panda, rng))[0] for _ in range(300)]
    assert max(folded) > 0 and ik.contacts(panda, panda.home_qpos()) == (0, 0)
