"""Video files through PyAV: constant frame rate on write, frame-exact decode on read.

Frames are ``uint8`` arrays of shape (H, W, 3) in RGB order. The writer stamps frame ``i``
with presentation time ``i / fps`` (time base ``1 / fps``), so decoding returns exactly the
frames written, in order, with no duplicated or dropped frames.

RGB ↔ YUV 4:2:0 (BT.601, limited range: what decoders assume for an untagged stream) is
converted with OpenCV rather than FFmpeg's swscale: in a process that has run MuJoCo's
renderer, swscale's conversion was measured to vary from run to run, which made the same
frames encode to different videos. OpenCV's conversion is bit-exact, so a video written
twice from the same frames is the same file, and decodes to the same frames.
"""

from __future__ import annotations

import collections
import contextlib
import heapq
import itertools
import math
import subprocess
import sys
import tempfile
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import av
import cv2
import numpy as np

from ego2robot.errors import InputError, ShapeError
from ego2robot.io.atomic import atomic_file


def fps_fraction(fps: float) -> Fraction:
    """A rational frame rate for the container (29.97 → 30000/1001)."""
    return Fraction(fps).limit_denominator(1001)


# FFmpeg's colour tags for which the OpenCV conversion (BT.601, limited range) is exact.
_BT601_OR_UNTAGGED = {2, 5, 6}  # AVCOL_SPC_UNSPECIFIED, BT470BG, SMPTE170M
_LIMITED_OR_UNTAGGED = {0, 1}  # AVCOL_RANGE_UNSPECIFIED, MPEG


def yuv420p_frame(rgb: np.ndarray) -> av.VideoFrame:
    """An (H, W, 3) RGB uint8 frame (H, W even) as a yuv420p ``av.VideoFrame`` (BT.601 limited)."""
    return av.VideoFrame.from_ndarray(cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2YUV_I420), format="yuv420p")


def rgb_of(frame: av.VideoFrame) -> np.ndarray:
    """A decoded frame as (H, W, 3) RGB uint8: OpenCV for untagged/BT.601 limited yuv420p,
    FFmpeg's own conversion for everything else (other matrices, full range, 10-bit…)."""
    if (
        frame.format.name == "yuv420p"
        and frame.width % 2 == 0
        and frame.height % 2 == 0
        and int(frame.colorspace) in _BT601_OR_UNTAGGED
        and int(frame.color_range) in _LIMITED_OR_UNTAGGED
    ):
        return cv2.cvtColor(frame.to_ndarray(), cv2.COLOR_YUV2RGB_I420)
    return frame.to_ndarray(format="rgb24")


@dataclass(frozen=True)
class VideoInfo:
    """What a video file declares about itself."""

    width: int
    height: int
    fps: float
    num_frames: int


# No macroblock-tree rate control: with mbtree on, this x264 build was measured to write
# different bitstreams for the same frames from the third encode of a process on, and under
# load (benchmarks/encode_determinism.py). Files grow ~14 % at the same CRF; encodes are
# then identical every time. Every H.264 writer of the project uses it.
X264_PARAMS = "no-mbtree=1"


def _encode(
    path: Path, frames: Iterable[np.ndarray], fps: float, crf: int, codec: str, x264_params: str = X264_PARAMS
) -> int:
    """Encode in this process (see :func:`write_video` for why it usually runs in a fresh one);
    ``x264_params`` other than the default only for benchmarks/encode_determinism.py."""
    count = 0
    with av.open(str(path), mode="w", format="mp4") as container:
        stream = None
        for frame in frames:
            if stream is None:
                height, width = frame.shape[:2]
                stream = container.add_stream(codec, rate=fps_fraction(fps))
                stream.width, stream.height = width, height
                stream.pix_fmt = "yuv420p"
                stream.time_base = 1 / fps_fraction(fps)
                # One encoder thread: x264's output depends on its thread count.
                options = {"crf": str(crf), "preset": "medium", "threads": "1"}
                if x264_params:
                    options["x264-params"] = x264_params
                stream.options = options
            video_frame = yuv420p_frame(frame)
            video_frame.pts = count
            for packet in stream.encode(video_frame):
                container.mux(packet)
            count += 1
        if stream is not None:
            for packet in stream.encode():
                container.mux(packet)
    return count


def _checked(frames: Iterable[np.ndarray]) -> Iterator[np.ndarray]:
    shape = None
    for frame in frames:
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise ShapeError("video frame", "(H, W, 3) uint8", frame.shape)
        if shape is None:
            shape = frame.shape
            if shape[0] % 2 or shape[1] % 2:
                raise ShapeError("video frame", "(even H, even W, 3)", frame.shape)
        elif frame.shape != shape:
            raise ShapeError("video frame", f"{shape} like the first frame", frame.shape)
        yield np.ascontiguousarray(frame)


def write_video(
    path: str | Path,
    frames: Iterable[np.ndarray],
    fps: float,
    *,
    crf: int = 17,
    codec: str = "libx264",
) -> int:
    """Encode RGB frames to ``path`` (H.264, yuv420p, constant frame rate); return the count.

    Width and height must be even (a yuv420p requirement). The file appears only when
    encoding has finished.

    The encoder runs in a fresh child process (``python -m ego2robot.io.video``) fed raw
    frames through a pipe, with macroblock-tree rate control off (:func:`_encode`): x264's
    bitstream was measured to change from run to run for the same frames with mbtree on
    (after a process's first encodes, in processes that rendered with Mesa's llvmpipe, and
    under load; ``benchmarks/encode_determinism.py``). With it off, outputs are identical
    every time; the child keeps the encoder's memory apart from the renderer's.
    """
    path = Path(path)
    checked = _checked(frames)
    first = next(checked, None)
    if first is None:
        raise ShapeError("video frames", "at least one frame", (0,))
    height, width = first.shape[:2]
    with atomic_file(path) as tmp, tempfile.TemporaryFile() as errors:
        worker = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "ego2robot.io.video",
                str(tmp),
                str(width),
                str(height),
                repr(float(fps)),
                str(crf),
                codec,
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=errors,
        )
        count = 0
        try:
            for frame in itertools.chain([first], checked):
                worker.stdin.write(frame.tobytes())
                count += 1
            worker.stdin.close()
        except BrokenPipeError:
            pass  # the worker died; its error is reported below
        except BaseException:
            worker.kill()
            worker.wait()
            raise
        out = worker.stdout.read()
        worker.wait()
        if worker.returncode != 0:
            errors.seek(0)
            last = (errors.read().decode(errors="replace").strip().splitlines() or ["no message"])[-1]
            raise InputError(path, f"video encoding failed: {last}")
        encoded = int(out.decode().strip() or -1)
        if encoded != count:
            raise InputError(path, f"encoder wrote {encoded} of {count} frames")
    return count


def _worker(argv: list[str]) -> int:
    """``python -m ego2robot.io.video OUT WIDTH HEIGHT FPS CRF CODEC``: raw RGB frames on stdin."""
    out, width, height, fps, crf, codec = argv
    w, h = int(width), int(height)
    size = w * h * 3

    def frames() -> Iterator[np.ndarray]:
        while True:
            data = sys.stdin.buffer.read(size)
            if len(data) < size:
                return
            yield np.frombuffer(data, np.uint8).reshape(h, w, 3)

    print(_encode(Path(out), frames(), float(fps), int(crf), codec))
    return 0


def _open(path: Path) -> av.container.InputContainer:
    if not path.is_file():
        raise InputError(path, "video file not found")
    try:
        container = av.open(str(path), mode="r")
    except (av.error.FFmpegError, OSError) as exc:
        raise InputError(path, f"not a readable video ({exc.__class__.__name__}: {exc})") from exc
    if not container.streams.video:
        container.close()
        raise InputError(path, "has no video stream")
    return container


def video_info(path: str | Path) -> VideoInfo:
    """Width, height, frame rate and frame count (counted by demuxing when not declared)."""
    path = Path(path)
    with _open(path) as container:
        stream = container.streams.video[0]
        rate = stream.average_rate or stream.guessed_rate
        if not rate:
            raise InputError(path, "video stream declares no frame rate")
        num_frames = stream.frames
        if not num_frames:
            num_frames = sum(1 for packet in container.demux(stream) if packet.size)
        return VideoInfo(stream.width, stream.height, float(rate), int(num_frames))


def iter_frames(path: str | Path) -> Iterator[np.ndarray]:
    """Decode every frame of ``path`` in presentation order as RGB ``uint8`` arrays."""
    path = Path(path)
    with _open(path) as container:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        try:
            for frame in container.decode(stream):
                yield rgb_of(frame)
        except av.error.FFmpegError as exc:
            raise InputError(path, f"video is corrupt or truncated ({exc})") from exc


# Seeking in iter_frames_at: a jump of more than this many frames to the next wanted frame
# seeks to the last keyframe at or before it (shorter jumps decode through).
_SEEK_AFTER = 250


class _KeyframeIndex:
    """Which frame of a video each keyframe is, from its packets alone (demuxed, never
    decoded), read only as far as asked.

    A packet's frame index is the number of packets with a smaller pts: that is how
    :func:`iter_frames` counts when the decoder gives one frame per packet in pts order. The
    packets must show nothing against it: every one has a pts, none repeats, none is marked
    for discarding (an edit list's lead-in, dropped by the decoder), the first is a
    keyframe and none comes before it. Indices are final below the largest dts read, as
    every packet has a pts no smaller than the dts before it (checked as read); decoding
    after a seek is then checked frame by frame (:func:`_frames_at`). Anything else makes
    the index unusable: :func:`iter_frames_at` decodes sequentially instead.
    """

    def __init__(self, path: Path):
        self._container = _open(path)
        self._packets = self._container.demux(self._container.streams.video[0])
        self._pts: list[int] = []
        self._seen: set[int] = set()
        self._keys: dict[int, int | None] = {}  # keyframe pts → its dts
        self._final_below: float = -math.inf  # packets left to read have a pts ≥ this
        self._sorted: np.ndarray | None = None
        self.usable = True

    def close(self) -> None:
        self._container.close()

    def _read(self) -> bool:
        """One more packet; False at the end of the stream or when the index is unusable."""
        try:
            for packet in self._packets:
                if not packet.size:
                    continue  # the end-of-stream flush packet
                pts, dts = packet.pts, packet.dts
                if (
                    pts is None
                    or pts in self._seen
                    or pts < self._final_below
                    or packet.is_discard
                    or (not self._pts and not packet.is_keyframe)
                    or (self._pts and pts < self._pts[0])
                ):
                    self.usable = False
                    return False
                self._pts.append(pts)
                self._seen.add(pts)
                self._sorted = None
                if packet.is_keyframe:
                    self._keys[pts] = dts
                if dts is not None:
                    self._final_below = max(self._final_below, dts)
                return True
        except av.error.FFmpegError:
            self.usable = False
            return False
        self._final_below = math.inf
        return False

    def _ranks(self) -> np.ndarray:
        if self._sorted is None:
            self._sorted = np.sort(np.asarray(self._pts, dtype=np.int64))
        return self._sorted

    def keyframe(self, index: int) -> tuple[int, int, int | None] | None:
        """(frame index, pts, dts) of the last keyframe at or before frame ``index``."""
        check_at = index + 1
        while self.usable:
            if len(self._pts) >= check_at:
                if np.count_nonzero(self._ranks() < self._final_below) > index:
                    break  # frame ``index`` and every keyframe before it are final
                check_at = len(self._pts) + 64
            if not self._read():
                break
        if not self.usable or not self._keys:
            return None
        keys = np.fromiter(self._keys, np.int64, len(self._keys))
        ranks = np.searchsorted(self._ranks(), keys)
        before = ranks <= index
        if not before.any():
            return None
        best = int(np.argmax(np.where(before, ranks, -1)))
        return int(ranks[best]), int(keys[best]), self._keys[int(keys[best])]

    def rank(self, pts: int | None) -> int | None:
        """The frame index of the keyframe at ``pts``, if read and final."""
        if not self.usable or pts not in self._keys or pts > self._final_below:
            return None
        return int(np.searchsorted(self._ranks(), pts))


class _Unverified(Exception):
    """Decoding after a seek disagreed with the packet index."""


def _decoded(packet: av.Packet) -> list[av.VideoFrame]:
    """The frames that decoding ``packet`` releases (a hook for tests to count decoding)."""
    return packet.decode()


def _seek(
    container: av.container.InputContainer,
    stream: av.VideoStream,
    index: _KeyframeIndex,
    key: tuple[int, int, int | None],
    limit: int,
) -> tuple[int, int, Iterator[av.Packet]]:
    """Seek to ``key`` (from :meth:`_KeyframeIndex.keyframe`): (frame index, pts, packets from
    there) of the keyframe landed on, which must be known and at or before frame ``limit``.
    Demuxers seek by pts (mp4 in FFmpeg 8) or by dts: the pts first, the dts if that overshoots."""
    for target in dict.fromkeys(ts for ts in key[1:] if ts is not None):
        try:
            container.seek(target, backward=True, any_frame=False, stream=stream)
        except av.error.FFmpegError as exc:
            raise _Unverified(f"seek failed ({exc})") from exc
        packets = container.demux(stream)
        first = next((p for p in packets if p.is_keyframe or not p.size), None)
        rank = index.rank(first.pts) if first is not None and first.size else None
        if rank is not None and rank <= limit:
            return rank, first.pts, itertools.chain([first], packets)
    raise _Unverified(f"seeking to frame {key[0]} landed elsewhere")


def _frames_at(path: Path, pending: collections.deque[int], seek: bool) -> Iterator[np.ndarray]:
    """The frames at ``pending`` (sorted frame indices, removed as yielded), seeking over
    long jumps when ``seek``; raises :class:`_Unverified` before yielding a frame whose
    index after a seek is in doubt."""
    with _open(path) as container, contextlib.ExitStack() as stack:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        packets: Iterator[av.Packet] = container.demux(stream)
        index: _KeyframeIndex | None = None
        t = 0  # index of the next frame the decoder gives
        floor = None  # after a seek: pts of the keyframe sought to; None: decoding from the start
        expected: list[int] = []  # pts not yet decoded since the seek, a heap
        last_pts, tried = None, None
        try:
            while pending:
                if seek and pending[0] - t > _SEEK_AFTER and tried != pending[0]:
                    tried = pending[0]
                    if index is None:
                        index = stack.enter_context(contextlib.closing(_KeyframeIndex(path)))
                    key = index.keyframe(pending[0])
                    if key is not None and key[0] > t:
                        t, floor, packets = _seek(container, stream, index, key, pending[0])
                        expected, last_pts = [], None
                packet = next(packets, None)
                if packet is None:
                    return  # past the last frame
                if floor is not None and packet.size:
                    if packet.pts is None:
                        raise _Unverified("a packet without pts after a seek")
                    if packet.pts >= floor:
                        heapq.heappush(expected, packet.pts)
                for frame in _decoded(packet):
                    if floor is not None:
                        pts = frame.pts
                        if pts is not None and pts < floor and last_pts is None:
                            continue  # a leading picture of the keyframe sought to: before frame t
                        in_order = last_pts is None or (pts is not None and pts > last_pts)
                        if pts is None or not expected or expected[0] != pts or not in_order:
                            raise _Unverified(f"frame pts {pts} out of order after a seek")
                        heapq.heappop(expected)
                        last_pts = pts
                    if t == pending[0]:
                        pending.popleft()
                        yield rgb_of(frame)
                        if not pending:
                            return
                    t += 1
        except av.error.FFmpegError as exc:
            raise InputError(path, f"video is corrupt or truncated ({exc})") from exc


def iter_frames_at(path: str | Path, indices: Iterable[int]) -> Iterator[np.ndarray]:
    """The frames at ``indices`` (in frame order), decoding no further than the last one.

    Frame ``i`` is the ``i``-th frame :func:`iter_frames` gives. A jump of more than
    ``_SEEK_AFTER`` frames to the next wanted one seeks to the last keyframe at or before
    it, whose frame index is known from the packets alone (:class:`_KeyframeIndex`), and
    decodes from there, each frame's pts checked against the packets'; where the index is
    unusable the video is decoded through, and where a check fails it is decoded again from
    the start for the frames not yet given.
    """
    path = Path(path)
    pending = collections.deque(sorted({int(i) for i in indices if int(i) >= 0}))  # no frame is at i < 0
    if not pending:
        return
    try:
        yield from _frames_at(path, pending, seek=True)
    except _Unverified:
        yield from _frames_at(path, pending, seek=False)


def iter_chunks(path: str | Path, ranges: Iterable[tuple[int, int]]) -> Iterator[tuple[int, np.ndarray]]:
    """``(start, frames[start:end])`` for each [start, end) of ``ranges``, decoding the video
    once: the ranges must be sorted (they may overlap), and only the frames of the current
    range are held, so memory follows the range length, not the video's. A range that runs
    past the last frame is cut short there."""
    path = Path(path)
    decoded = enumerate(iter_frames(path))
    held: collections.deque[tuple[int, np.ndarray]] = collections.deque()
    next_t, last_start = 0, 0
    for start, end in ranges:
        if start < last_start:
            raise ValueError(f"ranges must be sorted: {start} after a range starting at {last_start}")
        last_start = start
        while held and held[0][0] < start:
            held.popleft()
        while next_t < end:
            item = next(decoded, None)
            if item is None:
                break
            next_t = item[0] + 1
            if item[0] >= start:
                held.append(item)
        frames = [frame for t, frame in held if t < end]
        if start < end and (not frames or held[0][0] != start):
            raise InputError(path, f"video has no frame {start} (it has {next_t})")
        yield start, np.stack(frames)


def working_size(width: int, height: int, max_side_px: int | None) -> tuple[int, int]:
    """(width, height) of the episode video: the source size, or scaled down so that the
    long side is at most ``max_side_px``, rounded to even numbers (yuv420p needs them)."""
    scale = 1.0
    if max_side_px and max(width, height) > max_side_px:
        scale = max_side_px / max(width, height)
    if scale == 1.0 and width % 2 == 0 and height % 2 == 0:
        return width, height
    return max(2, 2 * round(width * scale / 2)), max(2, 2 * round(height * scale / 2))


def resized(frames: Iterable[np.ndarray], size: tuple[int, int]) -> Iterator[np.ndarray]:
    """The frames resized to ``size`` = (width, height) with an area filter, one at a time."""
    for frame in frames:
        yield frame if frame.shape[1::-1] == size else cv2.resize(frame, size, interpolation=cv2.INTER_AREA)


def read_frames(path: str | Path) -> np.ndarray:
    """All frames of a (short) video as one (T, H, W, 3) array; see :func:`iter_frames`."""
    frames = list(iter_frames(path))
    if not frames:
        raise InputError(path, "video holds no decodable frame")
    return np.stack(frames)


if __name__ == "__main__":
    raise SystemExit(_worker(sys.argv[1:]))
