"""Scripted egocentric manipulation: where the hands, arms, objects and head camera are.

An episode is a plan (which hand moves which object to which target, where everything
starts) and its animation: per frame, each hand's wrist pose and closure, the objects'
poses and the head camera pose. Everything is kinematic and deterministic by seed.

Each active hand runs: rest → reach above the object → descend → close (thumb and index
pinch the object across its width) → lift → carry → lower onto the target → open →
retreat → rest. The object is rigidly attached to the hand from the end of the closing
phase to the start of the opening phase.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ego2robot.geometry.camera import look_at_rotation
from ego2robot.geometry.rotations import align_vectors_exact, axis_angle, slerp_matrix
from ego2robot.sim import human_hand
from ego2robot.sim.scene import FOREARM, OBJECTS, TABLE_TOP_Z, UPPER_ARM, SceneObject

SHOULDER = {"right": np.array([0.10, -0.19, 1.08]), "left": np.array([0.10, 0.19, 1.08])}
HEAD = np.array([0.0, 0.0, 1.32])
HEAD_PITCH_DEG = 58.0
SIDE_SIGN = {"right": -1.0, "left": 1.0}  # world y of the hand's own side
# Phase durations (s) of one hand at the nominal 8 s episode; scaled to the real length.
PHASES = (
    ("rest", 0.40),
    ("reach", 1.40),
    ("descend", 0.60),
    ("close", 0.45),
    ("lift", 0.50),
    ("carry", 1.30),
    ("place", 0.55),
    ("open", 0.45),
    ("retreat", 1.20),
    ("settle", 1.15),
)
FINGER_CLEARANCE = 0.004  # gap between fingertip capsule and object face when closed (m)


@dataclass
class HandTask:
    side: str
    obj: str
    target: str
    start_s: float
    end_s: float


@dataclass
class EpisodePlan:
    """Initial object poses (name → 4×4), hand tasks and the instruction."""

    kind: str
    object_poses: dict[str, np.ndarray]
    tasks: list[HandTask]
    instruction: str
    head_phases: np.ndarray = field(default_factory=lambda: np.zeros(8))


@dataclass
class Animation:
    """Per-frame state of an episode (T frames)."""

    T_world_cam: np.ndarray  # (T, 4, 4), OpenCV camera axes
    wrist: dict[str, np.ndarray]  # side → (T, 3)
    hand_rotation: dict[str, np.ndarray]  # side → (T, 3, 3), hand frame in world
    closure: dict[str, np.ndarray]  # side → (T,)
    elbow: dict[str, np.ndarray]  # side → (T, 3)
    object_poses: dict[str, np.ndarray]  # name → (T, 4, 4)

    def keypoints_world(self, side: str) -> np.ndarray:
        """(T, 21, 3) hand keypoints in the world frame."""
        out = np.empty((len(self.wrist[side]), 21, 3))
        for t, (p, R, a) in enumerate(zip(self.wrist[side], self.hand_rotation[side], self.closure[side])):
            out[t] = p + human_hand.hand_keypoints(a, side) @ R.T
        return out


def _object(name: str) -> SceneObject:
    return next(o for o in OBJECTS if o.name == name)


def _pose(position: np.ndarray, yaw: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = axis_angle([0, 0, 1], yaw)
    T[:3, 3] = position
    return T


def _minimum_jerk(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


def grasp_rotation(side: str, approach_xy: np.ndarray, closure: float, tilt_deg: float) -> np.ndarray:
    """Hand orientation whose pinch (thumb − virtual fingertip) lies horizontal across
    ``approach_xy`` and whose fingers point along ``approach_xy`` tilted down by ``tilt_deg``."""
    keypoints = human_hand.hand_keypoints(closure, side)
    vf = 0.7 * keypoints[8] + 0.3 * keypoints[12]
    jaw_hand = keypoints[4] - vf
    approach = np.array([approach_xy[0], approach_xy[1], 0.0]) / np.linalg.norm(approach_xy)
    lateral = np.cross([0.0, 0.0, 1.0], approach)
    tilt = np.deg2rad(tilt_deg)
    distal = np.cos(tilt) * approach - np.sin(tilt) * np.array([0.0, 0.0, 1.0])
    candidates = [align_vectors_exact(jaw_hand, s * lateral, np.array([1.0, 0, 0]), distal) for s in (1, -1)]
    return max(candidates, key=lambda R: (R @ [1.0, 0, 0]) @ distal + 0.5 * (R @ [0, 0, 1.0])[2])


def pinch_centre(side: str, closure: float) -> np.ndarray:
    """TCP (midpoint of thumb tip and virtual fingertip) in the hand frame."""
    keypoints = human_hand.hand_keypoints(closure, side)
    return 0.5 * (keypoints[4] + 0.7 * keypoints[8] + 0.3 * keypoints[12])


def elbow_position(shoulder: np.ndarray, wrist: np.ndarray, side: str) -> np.ndarray:
    """Two-link arm: the elbow on the circle of solutions nearest a down-and-out pole."""
    L1, L2 = UPPER_ARM[0], FOREARM[0]
    offset = wrist - shoulder
    D = np.linalg.norm(offset)
    if not (abs(L1 - L2) + 1e-6 < D < L1 + L2):
        raise ValueError(f"wrist {wrist} is out of the {side} arm's reach (distance {D:.3f} m)")
    u = offset / D
    a = (L1**2 - L2**2 + D**2) / (2 * D)
    h = np.sqrt(max(L1**2 - a**2, 0.0))
    pole = np.array([0.0, 0.7 * SIDE_SIGN[side], -1.0])
    v = pole - (pole @ u) * u
    return shoulder + a * u + h * v / np.linalg.norm(v)


def _reachable(side: str, wrist: np.ndarray, margin: float = 0.02) -> bool:
    D = np.linalg.norm(wrist - SHOULDER[side])
    return 0.18 < D < UPPER_ARM[0] + FOREARM[0] - margin


def plan_episode(kind: str, rng: np.random.Generator, duration_s: float) -> EpisodePlan:
    """Place the objects and assign tasks for a ``right``, ``left`` or ``bimanual`` episode."""
    sides = {"right": ["right"], "left": ["left"], "bimanual": ["left", "right"]}[kind]
    graspables = [o.name for o in OBJECTS if o.graspable]
    for _attempt in range(2000):
        chosen = list(rng.choice(graspables, size=len(sides), replace=False))
        targets = ["plate", "tray"] if kind == "bimanual" else [str(rng.choice(["plate", "tray"]))]
        poses: dict[str, np.ndarray] = {}
        ok = True
        for side, obj, target in zip(sides, chosen, targets):
            sign = SIDE_SIGN[side]
            poses[obj] = np.array([rng.uniform(0.36, 0.52), sign * rng.uniform(0.02, 0.26), 0.0])
            poses[target] = np.array([rng.uniform(0.45, 0.62), sign * rng.uniform(-0.12, 0.22), 0.0])
        others = [o for o in graspables if o not in chosen]
        for obj in others:
            poses[obj] = np.array([rng.uniform(0.35, 0.85), rng.uniform(-0.45, 0.45), 0.0])
        for target in ("plate", "tray"):
            poses.setdefault(target, np.array([rng.uniform(0.55, 0.85), rng.uniform(-0.4, 0.4), 0.0]))
        names = list(poses)
        radius = {n: max(_object(n).size[:2]) if _object(n).geom == "box" else _object(n).size[0] for n in names}
        for i, a in enumerate(names):
            for b in names[i + 1 :]:
                if np.linalg.norm(poses[a][:2] - poses[b][:2]) < radius[a] + radius[b] + 0.03:
                    ok = False
        if ok:
            for side, obj, target in zip(sides, chosen, targets):
                for name in (obj, target):
                    wrist = _grasp_wrist(side, poses[name] + [0, 0, TABLE_TOP_Z + 0.05], _object(obj))
                    ok &= _reachable(side, wrist)
        if ok:
            break
    else:
        raise RuntimeError(f"could not place objects for a {kind} episode")
    object_poses = {}
    for name, position in poses.items():
        obj = _object(name)
        yaw = rng.uniform(-np.pi, np.pi) if obj.geom != "box" else 0.0
        object_poses[name] = _pose(position + [0, 0, TABLE_TOP_Z + obj.half_height], yaw)
    tasks = []
    offsets = [0.0, rng.uniform(0.2, 0.5)] if kind == "bimanual" else [0.0]
    for side, obj, target, offset in zip(sides, chosen, targets, offsets):
        # Align cubes with the jaw line so the pinch closes on two faces.
        if _object(obj).geom == "box":
            approach = object_poses[obj][:2, 3] - SHOULDER[side][:2]
            yaw = np.arctan2(approach[1], approach[0]) + rng.uniform(-0.12, 0.12)
            object_poses[obj][:3, :3] = axis_angle([0, 0, 1], yaw)
        tasks.append(HandTask(side, obj, target, offset * duration_s / 8.0, duration_s * (1 - 0.3 * offset / 8.0)))
    if kind == "bimanual":
        by_side = {t.side: t for t in tasks}
        instruction = (
            f"put the {by_side['left'].obj} on the {by_side['left'].target} with the left hand "
            f"and the {by_side['right'].obj} on the {by_side['right'].target} with the right hand"
        )
    else:
        instruction = f"pick up the {tasks[0].obj} and put it on the {tasks[0].target}"
    return EpisodePlan(kind, object_poses, tasks, instruction, head_phases=rng.uniform(0, 2 * np.pi, 8))


def _grasp_wrist(side: str, tcp: np.ndarray, obj: SceneObject) -> np.ndarray:
    closure = human_hand.closure_for_width(obj.width + 2 * human_hand.RADII["index"] + FINGER_CLEARANCE)
    approach = tcp[:2] - SHOULDER[side][:2]
    R = grasp_rotation(side, approach, closure, tilt_deg=40.0)
    return tcp - R @ pinch_centre(side, closure)


def _hand_keyposes(task: HandTask, plan: EpisodePlan) -> list[tuple[str, np.ndarray, np.ndarray, float]]:
    """(phase, wrist, rotation, closure) at the end of each phase."""
    side = task.side
    obj = _object(task.obj)
    start = plan.object_poses[task.obj][:3, 3]
    target_top = plan.object_poses[task.target][:3, 3][2] + _object(task.target).half_height
    place = np.array([*plan.object_poses[task.target][:2, 3], target_top + obj.half_height + 0.002])
    closed = human_hand.closure_for_width(obj.width + 2 * human_hand.RADII["index"] + FINGER_CLEARANCE)
    approach = start[:2] - SHOULDER[side][:2]
    R_grasp = grasp_rotation(side, approach, closed, tilt_deg=40.0)
    # Keep the object's orientation in the hand: carry with the grasp rotation turned about z.
    yaw = np.arctan2(*(place[:2] - SHOULDER[side][:2])[::-1]) - np.arctan2(*approach[::-1])
    R_place = axis_angle([0, 0, 1], yaw) @ R_grasp
    tcp_closed = pinch_centre(side, closed)
    tcp_open = pinch_centre(side, 0.0)
    grasp_tcp = start.copy()
    wrist_grasp = grasp_tcp - R_grasp @ tcp_closed
    # Open hand positioned so its pinch centre sits over the same point.
    wrist_pre = grasp_tcp + [0, 0, 0.08] - R_grasp @ tcp_open
    wrist_open_at_grasp = grasp_tcp - R_grasp @ tcp_open
    wrist_place = place - R_place @ tcp_closed
    rest = SHOULDER[side] + np.array([0.22, -0.06 * SIDE_SIGN[side], -0.21])
    R_rest = grasp_rotation(side, np.array([1.0, -0.25 * SIDE_SIGN[side]]), 0.15, tilt_deg=12.0)
    retreat = wrist_place + [-0.06, 0.0, 0.10]
    return [
        ("rest", rest, R_rest, 0.15),
        ("reach", wrist_pre, R_grasp, 0.0),
        ("descend", wrist_open_at_grasp, R_grasp, 0.0),
        ("close", wrist_grasp, R_grasp, closed),
        ("lift", wrist_grasp + [0, 0, 0.10], R_grasp, closed),
        ("carry", wrist_place + [0, 0, 0.09], R_place, closed),
        ("place", wrist_place, R_place, closed),
        ("open", wrist_place - R_place @ (tcp_open - tcp_closed), R_place, 0.0),
        ("retreat", retreat, R_place, 0.1),
        ("settle", rest, R_rest, 0.15),
    ]


def animate(plan: EpisodePlan, fps: float, num_frames: int) -> Animation:
    """Sample the plan at ``fps`` for ``num_frames`` frames."""
    times = np.arange(num_frames) / fps
    wrist, rotation, closure, elbow = {}, {}, {}, {}
    object_poses = {name: np.repeat(pose[None], num_frames, axis=0) for name, pose in plan.object_poses.items()}
    for task in plan.tasks:
        keys = _hand_keyposes(task, plan)
        nominal = np.array([d for _, d in PHASES])
        ends = task.start_s + np.cumsum(nominal) * (task.end_s - task.start_s) / nominal.sum()
        starts = np.concatenate([[task.start_s], ends[:-1]])
        w = np.empty((num_frames, 3))
        R = np.empty((num_frames, 3, 3))
        a = np.empty(num_frames)
        for t, time in enumerate(times):
            k = int(np.searchsorted(ends, time, side="right"))
            if k == 0 and time < starts[0]:
                _, w[t], R[t], a[t] = keys[0]
                continue
            if k >= len(keys):
                _, w[t], R[t], a[t] = keys[-1]
                continue
            _, p1, R1, a1 = keys[k]
            _, p0, R0, a0 = keys[k - 1] if k > 0 else keys[0]
            # clipped: the polynomial can round to just above 1 near a phase's end
            s = min(1.0, max(0.0, float(_minimum_jerk(np.array((time - starts[k]) / (ends[k] - starts[k]))))))
            w[t] = (1 - s) * p0 + s * p1
            R[t] = slerp_matrix(R0, R1, s)
            a[t] = (1 - s) * a0 + s * a1
        wrist[task.side], rotation[task.side], closure[task.side] = w, R, a
        elbow[task.side] = np.array([elbow_position(SHOULDER[task.side], p, task.side) for p in w])
        # The object rides with the hand from the end of 'close' to the end of 'place'.
        names = [n for n, _ in PHASES]
        attach, release = ends[names.index("close")], ends[names.index("place")]
        T_hand = np.tile(np.eye(4), (num_frames, 1, 1))
        T_hand[:, :3, :3], T_hand[:, :3, 3] = R, w
        t_attach = int(np.clip(np.ceil(attach * fps), 0, num_frames - 1))
        offset = np.linalg.inv(T_hand[t_attach]) @ object_poses[task.obj][t_attach]
        for t, time in enumerate(times):
            if time >= release:
                object_poses[task.obj][t] = object_poses[task.obj][t - 1] if t > 0 else object_poses[task.obj][t]
            elif time >= attach:
                object_poses[task.obj][t] = T_hand[t] @ offset
    return Animation(_head_camera(plan, times, wrist), wrist, rotation, closure, elbow, object_poses)


def _head_camera(plan: EpisodePlan, times: np.ndarray, wrist: dict[str, np.ndarray]) -> np.ndarray:
    """Head-mounted camera: slow drift and small rotations, gaze following the hands."""
    ph = plan.head_phases
    wrists = np.mean([w for w in wrist.values()], axis=0)
    gaze_yaw = 0.3 * np.arctan2(wrists[:, 1], wrists[:, 0] - HEAD[0])
    yaw = gaze_yaw + np.deg2rad(3.0) * np.sin(2 * np.pi * times / 9.0 + ph[0])
    pitch = np.deg2rad(
        HEAD_PITCH_DEG + 2.5 * np.sin(2 * np.pi * times / 6.5 + ph[1]) + 0.4 * np.sin(2 * np.pi * 1.3 * times + ph[2])
    )
    roll = np.deg2rad(1.5 * np.sin(2 * np.pi * times / 7.7 + ph[3]))
    position = HEAD + np.stack(
        [
            0.015 * np.sin(2 * np.pi * times / 8.3 + ph[4]),
            0.02 * np.sin(2 * np.pi * times / 10.1 + ph[5]),
            0.01 * np.sin(2 * np.pi * times / 5.9 + ph[6]),
        ],
        axis=1,
    )
    poses = np.tile(np.eye(4), (len(times), 1, 1))
    for t in range(len(times)):
        forward = np.array([np.cos(pitch[t]) * np.cos(yaw[t]), np.cos(pitch[t]) * np.sin(yaw[t]), -np.sin(pitch[t])])
        R = look_at_rotation(forward)
        poses[t, :3, :3] = axis_angle(forward, roll[t]) @ R
        poses[t, :3, 3] = position[t]
    return poses
