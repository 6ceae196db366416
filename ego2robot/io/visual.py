"""Files of the visual stages under ``data/visual/{source}/{episode}/``.

::

    masks.npz    mask_bits (T, H, ⌈W/8⌉) uint8  person masks, bit-packed along x;
                 width, height
    inpaint.npz  region_bits (T, H, ⌈W/8⌉) uint8  filled pixels, bit-packed;
                 pixels (N, 3) uint8  their RGB values, frame by frame in row-major order;
                 counts (T,) int64  pixels per frame; width, height
    depth.npz    kind "sensor" | "model": depth (T, H, W) float16, metres (inf = nothing);
                 kind "plane": normal (3,), offset (), the world plane n·x = offset;
                 kind "none": nothing known (no gripper pixel is ever hidden)

The inpainted video is not stored whole: frame t is the decoded ``rgb.mp4`` frame t with the
region's pixels replaced (:meth:`Inpainted.apply`). That keeps every other pixel
bit-identical to the source by construction and the file a fraction of a lossless video.

Readers for the stages that walk an episode frame by frame (:func:`open_masks`,
:func:`read_inpainted`) keep the masks bit-packed and unpack one frame at a time: a
3-minute episode at 640×360 is 1.2 GB of unpacked masks but 155 MB packed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ego2robot.errors import InputError, ShapeError
from ego2robot.geometry.plane import plane_depth_at
from ego2robot.io.episode import EpisodeMeta, read_npz, write_npz
from ego2robot.io.video import video_info


def pack(masks: np.ndarray) -> np.ndarray:
    """(T, H, W) bool → (T, H, ⌈W/8⌉) uint8."""
    return np.packbits(np.asarray(masks, bool), axis=-1)


def unpack(bits: np.ndarray, width: int) -> np.ndarray:
    """Inverse of :func:`pack`."""
    return np.unpackbits(bits, axis=-1, count=width).astype(bool)


def write_mask_bits(path: str | Path, bits: np.ndarray, width: int) -> None:
    """Write masks already packed by :func:`pack` ((T, H, ⌈W/8⌉) uint8)."""
    if bits.ndim != 3 or bits.dtype != np.uint8 or bits.shape[2] != (width + 7) // 8:
        raise ShapeError("mask bits", f"(T, H, {(width + 7) // 8}) uint8", bits.shape)
    write_npz(path, mask_bits=bits, width=np.int64(width), height=np.int64(bits.shape[1]))


@dataclass
class PackedMasks:
    """(T, H, W) bool masks kept bit-packed; indexing a frame unpacks that frame only."""

    bits: np.ndarray  # (T, H, ⌈W/8⌉) uint8
    width: int

    @property
    def shape(self) -> tuple[int, int, int]:
        return (len(self.bits), self.bits.shape[1], self.width)

    def __len__(self) -> int:
        return len(self.bits)

    def __getitem__(self, t: int) -> np.ndarray:
        return unpack(self.bits[t], self.width)

    def frames(self, start: int, end: int) -> np.ndarray:
        """(end − start, H, W) bool masks of frames [start, end)."""
        return unpack(self.bits[start:end], self.width)


def open_masks(path: str | Path) -> PackedMasks:
    """The masks of ``masks.npz``, still packed (see :class:`PackedMasks`)."""
    data = read_npz(path)
    try:
        return PackedMasks(data["mask_bits"], int(data["width"]))
    except KeyError as exc:
        raise InputError(path, f"not a masks file: missing {exc}") from None


def episode_video(episode_dir: str | Path, meta: EpisodeMeta) -> Path:
    """The episode's ``rgb.mp4``, checked to have the frame size ``episode.json`` gives."""
    path = Path(episode_dir) / "rgb.mp4"
    info = video_info(path)
    if (info.width, info.height) != (meta.width, meta.height):
        raise InputError(path, f"frames are {info.width}x{info.height}, episode.json says {meta.width}x{meta.height}")
    return path


def episode_masks(path: str | Path, meta: EpisodeMeta) -> PackedMasks:
    """The masks file of the episode ``meta`` describes (:func:`open_masks`), checked to be
    one mask per frame at its size."""
    masks = open_masks(path)
    if masks.shape != (meta.num_frames, meta.height, meta.width):
        raise InputError(
            path, f"masks {masks.shape} do not match the video ({meta.num_frames}, {meta.height}, {meta.width})"
        )
    return masks


@dataclass
class Inpainted:
    """The stored fill of an episode; :meth:`apply` turns a source frame into its fill."""

    region_masks: PackedMasks  # the filled pixels, (T, H, W), packed
    pixels: np.ndarray  # (N, 3) uint8
    offsets: np.ndarray  # (T + 1,) start of each frame's pixels

    @property
    def region(self) -> np.ndarray:
        """All fill regions unpacked, (T, H, W) bool."""
        return self.region_masks.frames(0, len(self.region_masks))

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.region_masks.shape

    def apply(self, t: int, frame: np.ndarray) -> np.ndarray:
        out = frame.copy()
        out[self.region_masks[t]] = self.pixels[self.offsets[t] : self.offsets[t + 1]]
        return out


def write_inpainted_parts(path: str | Path, region_bits: np.ndarray, pixels: list[np.ndarray], width: int) -> None:
    """Store an inpainted video assembled block by block: ``region_bits`` (T, H, ⌈W/8⌉)
    packed regions and, per frame in order, its region's (n_t, 3) uint8 fill pixels."""
    if len(pixels) != len(region_bits):
        raise ShapeError("inpainted pixels", f"one array per frame ({len(region_bits)})", (len(pixels),))
    counts = np.array([len(p) for p in pixels], np.int64)
    flat = np.concatenate(pixels).astype(np.uint8) if pixels else np.zeros((0, 3), np.uint8)
    write_npz(
        path,
        region_bits=region_bits,
        pixels=flat.reshape(-1, 3),
        counts=counts,
        width=np.int64(width),
        height=np.int64(region_bits.shape[1]),
    )


def read_inpainted(path: str | Path) -> Inpainted:
    data = read_npz(path)
    try:
        region = PackedMasks(data["region_bits"], int(data["width"]))
        pixels, counts = data["pixels"], data["counts"]
    except KeyError as exc:
        raise InputError(path, f"not an inpaint file: missing {exc}") from None
    if pixels.shape != (int(counts.sum()), 3) or len(counts) != len(region):
        raise InputError(path, f"inconsistent: {pixels.shape[0]} pixels for counts summing to {int(counts.sum())}")
    return Inpainted(region, pixels, np.concatenate([[0], np.cumsum(counts)]))


@dataclass
class SceneDepth:
    """Per-frame scene depth D_scene of Eq. 9, whatever produced it."""

    kind: str
    depth: np.ndarray | None = None  # (T, H, W) for sensor / model
    normal: np.ndarray | None = None  # plane
    offset: float = 0.0

    def under(self, t: int, K: np.ndarray, T_world_cam: np.ndarray, where: np.ndarray) -> np.ndarray:
        """(H, W) depth that is exact on ``where`` and +inf elsewhere: Eq. 9 only reads the
        scene depth under the gripper, so the plane is intersected there alone."""
        out = np.full(where.shape, np.inf, np.float32)
        if self.kind == "none" or not where.any():
            return out
        v, u = np.nonzero(where)
        if self.kind == "plane":
            out[v, u] = plane_depth_at(self.normal, self.offset, K, T_world_cam, u, v)
        else:
            out[v, u] = self.depth[t][v, u]
        return out


def write_depth(path: str | Path, depth: SceneDepth) -> None:
    if depth.kind == "none":
        write_npz(path, kind=np.str_("none"))
    elif depth.kind == "plane":
        write_npz(path, kind=np.str_("plane"), normal=np.asarray(depth.normal, float), offset=np.float64(depth.offset))
    else:
        write_npz(path, kind=np.str_(depth.kind), depth=np.asarray(depth.depth).astype(np.float16))


def read_depth(path: str | Path) -> SceneDepth:
    data = read_npz(path)
    kind = str(data.get("kind", ""))
    if kind == "none":
        return SceneDepth("none")
    if kind == "plane":
        return SceneDepth("plane", normal=data["normal"], offset=float(data["offset"]))
    if kind in ("sensor", "model") and "depth" in data:
        return SceneDepth(kind, depth=data["depth"])
    raise InputError(path, f"not a depth file (kind {kind!r})")
