"""The episode folder: the contract between the sources and every later stage.

::

    episode.json     EpisodeMeta below
    rgb.mp4          the frames (constant frame rate)
    camera.parquet   per frame: T_world_cam (4×4 row-major, OpenCV camera axes)
    hands.parquet    per frame and hand: 21×3 keypoints in the camera frame, confidence, valid
    gt/              synthetic source only: arm_mask.npz, clean_plate.npz, depth.npz

After ingest (Path A) or segment (Path B) nothing downstream knows which path an episode
came from.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.errors import InputError
from ego2robot.io.atomic import atomic_file, write_text_atomic

SCHEMA_VERSION = 1
EPISODE_FILES = ("episode.json", "rgb.mp4", "camera.parquet", "hands.parquet")
ARM_JOINTS_FILE = "arms.npz"  # optional: per side (T, k, 3) arm chain, shoulder → wrist, camera frame


# Plausible pinhole fields of view (degrees): narrower is a telephoto no egocentric camera
# uses, wider is past what a pinhole model can describe (fisheye footage must be undistorted).
MIN_FOV_DEG = 5.0
# The most an .npz's arrays may make read_npz allocate (a 10-minute 1080p episode's masks
# and depth stay well under it).
MAX_NPZ_BYTES = 16 << 30
MAX_FOV_DEG = 170.0


@dataclass
class EpisodeMeta:
    """``episode.json``: what every later stage needs to know about an episode.

    ``K`` is the 3×3 pinhole intrinsics in pixels with OpenCV's convention (the centre of
    pixel (u, v) sits at coordinates (u, v)). ``camera_motion`` says where ``T_world_cam``
    came from: ``source`` (given by the dataset), ``estimated`` or ``static``.
    """

    source: str
    episode: str
    fps: float
    width: int
    height: int
    num_frames: int
    instruction: str
    hands: list[str]
    K: list[list[float]]
    has_sensor_depth: bool = False
    has_ground_truth: bool = False
    camera_motion: str = "source"
    provenance: dict[str, Any] = field(default_factory=dict)
    schema_version: int = SCHEMA_VERSION

    @property
    def intrinsics(self) -> np.ndarray:
        return np.asarray(self.K, dtype=np.float64)

    def validate(self, path: str | Path) -> None:
        """Raise :class:`InputError` naming ``path`` when a field is unusable."""
        if not self.num_frames >= 1:
            raise InputError(path, f"num_frames must be >= 1, got {self.num_frames}")
        if not (self.fps > 0 and np.isfinite(self.fps)):
            raise InputError(path, f"fps must be positive, got {self.fps}")
        if self.width < 1 or self.height < 1:
            raise InputError(path, f"image size must be positive, got {self.width}x{self.height}")
        K = self.intrinsics
        if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise InputError(path, f"intrinsics K must be a finite 3x3 with fx, fy > 0, got {self.K}")
        fov_x = np.degrees(2 * np.arctan2(self.width / 2, K[0, 0]))
        fov_y = np.degrees(2 * np.arctan2(self.height / 2, K[1, 1]))
        if not (min(fov_x, fov_y) >= MIN_FOV_DEG and max(fov_x, fov_y) <= MAX_FOV_DEG):
            raise InputError(
                path,
                f"intrinsics K give a {fov_x:.3g}° x {fov_y:.3g}° field of view for "
                f"{self.width}x{self.height} pixels, outside [{MIN_FOV_DEG}, {MAX_FOV_DEG}]°: K = {self.K}",
            )
        cx, cy = K[0, 2], K[1, 2]
        if not (-0.5 * self.width <= cx <= 1.5 * self.width and -0.5 * self.height <= cy <= 1.5 * self.height):
            raise InputError(
                path, f"principal point ({cx:.4g}, {cy:.4g}) lies far outside the {self.width}x{self.height} image"
            )
        unknown = set(self.hands) - {"left", "right"}
        if unknown:
            raise InputError(path, f"hands must be 'left'/'right', got {sorted(unknown)}")


def write_meta(folder: str | Path, meta: EpisodeMeta) -> None:
    """Write ``episode.json`` atomically."""
    write_text_atomic(Path(folder) / "episode.json", json.dumps(asdict(meta), indent=2) + "\n")


def read_meta(folder: str | Path) -> EpisodeMeta:
    """Read and validate ``episode.json`` of an episode folder."""
    path = Path(folder) / "episode.json"
    if not path.is_file():
        raise InputError(path, "episode.json not found")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(path, f"not valid JSON ({exc})") from exc
    try:
        meta = EpisodeMeta(**data)
    except TypeError as exc:
        raise InputError(path, f"fields do not match the episode contract ({exc})") from exc
    meta.validate(path)
    return meta


def write_npz(path: str | Path, **arrays: np.ndarray) -> None:
    """Write compressed arrays atomically (read back with ``np.load(allow_pickle=False)``)."""
    with atomic_file(path) as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, **arrays)


def _check_npz_sizes(path: Path, max_bytes: int) -> None:
    """Refuse an ``.npz`` whose members' headers declare more than ``max_bytes`` in all,
    before any of them is read (a tiny file can claim a terabyte)."""
    total = 0
    with zipfile.ZipFile(path) as archive:
        for member in archive.infolist():
            with archive.open(member) as handle:
                version = np.lib.format.read_magic(handle)
                read_header = (
                    np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                )
                shape, _, dtype = read_header(handle)
            total += int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
            if total > max_bytes:
                raise InputError(
                    path,
                    f"'{member.filename}' of shape {tuple(shape)} takes the arrays past the "
                    f"{max_bytes >> 30} GiB limit",
                )


def read_npz(path: str | Path, max_bytes: int = MAX_NPZ_BYTES) -> dict[str, np.ndarray]:
    """Read an ``.npz`` written by :func:`write_npz`; object arrays (pickles) are refused, and
    so are files whose arrays would take more than ``max_bytes`` of memory."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    try:
        _check_npz_sizes(path, max_bytes)
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except ValueError as exc:
        raise InputError(path, f"refused: holds pickled objects or is corrupt ({exc})") from exc
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(path, f"not a readable .npz ({exc})") from exc


def read_arm_joints(folder: str | Path, num_frames: int) -> dict[str, np.ndarray]:
    """side → (T, k, 3) arm chain in the camera frame (metres, NaN where unknown) from the
    episode's optional ``arms.npz`` (sources that record the arm, e.g. EgoDex's shoulder,
    elbow and wrist); {} when the episode has none."""
    path = Path(folder) / ARM_JOINTS_FILE
    if not path.is_file():
        return {}
    arms = read_npz(path)
    for side, chain in arms.items():
        if side not in ("left", "right") or chain.ndim != 3 or chain.shape[0] != num_frames or chain.shape[2] != 3:
            raise InputError(
                path, f"{side!r}: expected a 'left'/'right' array of shape ({num_frames}, k, 3), got {chain.shape}"
            )
    return {side: np.asarray(chain, float) for side, chain in arms.items()}
