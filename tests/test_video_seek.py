"""``iter_frames_at`` seeks over long jumps and still gives exactly the frames that full
sequential decoding (``iter_frames``) gives at those indices, bit for bit."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import av
import cv2
import numpy as np
import pytest

from ego2robot.io import video

N = 200  # frames of each test video (64 x 48)


def _scene(n: int, h: int = 48, w: int = 64) -> list[np.ndarray]:
    """A smooth texture panning right (P- and B-frames pay off), inverted every 37 frames."""
    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur(rng.integers(0, 255, (h, w + 2 * n, 3), dtype=np.uint8), (0, 0), 3)
    frames = [np.ascontiguousarray(texture[:, 2 * t : 2 * t + w]) for t in range(n)]
    for t in range(0, n, 37):
        frames[t] = 255 - frames[t]
    return frames


def _write(
    path: Path,
    n: int,
    codec: str,
    options: dict[str, str],
    fmt: str = "mp4",
    pts=lambda i: i,
    time_base: Fraction = Fraction(1, 30),
) -> Path:
    with av.open(str(path), "w", format=fmt) as container:
        stream = container.add_stream(codec, rate=30)
        stream.width, stream.height, stream.pix_fmt = 64, 48, "yuv420p"
        stream.time_base = time_base
        stream.options = options
        for i, rgb in enumerate(_scene(n)):
            frame = video.yuv420p_frame(rgb)
            frame.pts = pts(i)
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return path


H264 = {"g": "12", "bf": "2", "threads": "1"}
VIDEOS = {
    "h264": ("libx264", H264, "mp4", lambda i: i, Fraction(1, 30)),
    "h264_open_gop": ("libx264", {**H264, "bf": "3", "x264-params": "open-gop=1"}, "mp4", lambda i: i, Fraction(1, 30)),
    "mpeg4": ("mpeg4", {"g": "12", "bf": "2"}, "mp4", lambda i: i, Fraction(1, 30)),
    "late_start": ("libx264", H264, "matroska", lambda i: i + 100, Fraction(1, 30)),
    # Irregular steps: the frame index comes from packet order, not from a frame rate.
    "vfr": ("libx264", H264, "mp4", lambda i: 3 * i + (i * i) % 3 + 5 * (i // 7), Fraction(1, 90)),
}


@pytest.fixture(scope="module")
def videos(tmp_path_factory) -> dict[str, tuple[Path, list[np.ndarray], list[int]]]:
    """name → (path, every frame decoded sequentially, frame indices of the keyframes)."""
    out = {}
    folder = tmp_path_factory.mktemp("seek")
    for name, (codec, options, fmt, pts, time_base) in VIDEOS.items():
        path = _write(folder / f"{name}.{'mkv' if fmt == 'matroska' else fmt}", N, codec, options, fmt, pts, time_base)
        frames = list(video.iter_frames(path))
        with av.open(str(path)) as container:
            key_pts = {p.pts for p in container.demux(video=0) if p.size and p.is_keyframe}
        with av.open(str(path)) as container:
            decoded_pts = [frame.pts for frame in container.decode(video=0)]
        out[name] = (path, frames, [t for t, p in enumerate(decoded_pts) if p in key_pts])
    return out


@pytest.fixture
def decoded(monkeypatch) -> list[int]:
    """Counts the frames iter_frames_at decodes (one entry per packet decoded)."""
    counts: list[int] = []
    decode = video._decoded

    def counting(packet):
        frames = decode(packet)
        counts.append(len(frames))
        return frames

    monkeypatch.setattr(video, "_decoded", counting)
    return counts


def _check(path: Path, frames: list[np.ndarray], indices: list[int]) -> None:
    got = list(video.iter_frames_at(path, indices))
    want = sorted({i for i in indices if 0 <= i < len(frames)})
    assert len(got) == len(want), indices
    for i, frame in zip(want, got, strict=True):
        assert np.array_equal(frame, frames[i]), f"frame {i} of {indices}"


def test_test_videos_are_what_they_claim(videos):
    assert all(len(frames) == N for _, frames, _ in videos.values())
    for name in ("h264", "mpeg4"):
        path = videos[name][0]
        with av.open(str(path)) as container:
            types = {int(frame.pict_type) for frame in container.decode(video=0)}
        assert {1, 2, 3} <= types, (name, types)  # AV_PICTURE_TYPE_I, _P, _B
    assert len(videos["h264"][2]) >= 10  # short GOPs: many keyframes to seek to
    with av.open(str(videos["h264_open_gop"][0])) as container:
        packets = [(p.pts, p.is_keyframe) for p in container.demux(video=0) if p.size]
    # Open GOP: some keyframe is followed in decoding order by a frame shown before it.
    assert any(key and any(q < pts for q, _ in packets[k + 1 : k + 5]) for k, (pts, key) in enumerate(packets))
    with av.open(str(videos["late_start"][0])) as container:
        assert min(p.pts for p in container.demux(video=0) if p.size) > 0
    with av.open(str(videos["vfr"][0])) as container:
        steps = np.diff(sorted(p.pts for p in container.demux(video=0) if p.size))
    assert len(set(steps.tolist())) > 2


@pytest.fixture
def passes(monkeypatch) -> list[bool]:
    """Records each decoding pass of iter_frames_at: True seeking, False the fallback."""
    record: list[bool] = []
    frames_at = video._frames_at

    def recording(path, pending, seek):
        record.append(seek)
        return frames_at(path, pending, seek)

    monkeypatch.setattr(video, "_frames_at", recording)
    return record


@pytest.mark.parametrize("name", list(VIDEOS))
def test_seeking_gives_the_sequential_frames(videos, decoded, passes, monkeypatch, name):
    path, frames, keyframes = videos[name]
    monkeypatch.setattr(video, "_SEEK_AFTER", 0)  # seek on every jump that passes a keyframe
    across = sorted({k + d for k in keyframes[1:6] for d in (-1, 0, 1)})
    cases = [
        [0],
        [1],
        [5],
        [11, 12, 13],
        across,
        [N - 1],
        [N - 2, N - 1],
        [150, 3, 150, 77, 3],
        list(range(100, 130)),
        [60, 190],
        [40, 41, 120, 199],
        keyframes[-3:],
        [N + 50],
        [N - 1, N + 5],
    ]
    for indices in cases:
        _check(path, frames, indices)
    assert all(passes), f"{name}: fell back to sequential decoding"  # every seek checked out
    decoded.clear()
    _check(path, frames, [N - 1])
    assert sum(decoded) < N // 2, f"{name}: decoded {sum(decoded)} frames for frame {N - 1}"


def test_far_frame_does_not_decode_everything(tmp_path, decoded):
    path = _write(tmp_path / "long.mp4", 400, "libx264", H264)
    frames = list(video.iter_frames(path))
    decoded.clear()
    _check(path, frames, [380, 381, 399])
    assert 3 <= sum(decoded) < 60  # one GOP of 12, with the encoder's delay, not 400


def test_near_frames_decode_sequentially(videos, decoded):
    path, frames, _ = videos["h264"]
    _check(path, frames, [0, 30, 150])  # no jump over _SEEK_AFTER (250): no seek, no index
    assert sum(decoded) == 151


def test_keyframe_index_matches_sequential_order(videos):
    for name, (path, _, keyframes) in videos.items():
        index = video._KeyframeIndex(path)
        try:
            for k in keyframes:
                assert index.keyframe(k)[0] == k, name
                assert index.keyframe(k + 1)[0] == max(j for j in keyframes if j <= k + 1), name
        finally:
            index.close()


def test_stream_without_pts_falls_back(tmp_path, decoded, passes, monkeypatch):
    """A raw H.264 stream has no timestamps: no index, sequential decode, still exact."""
    path = _write(tmp_path / "raw.h264", 120, "libx264", H264, fmt="h264")
    frames = list(video.iter_frames(path))
    monkeypatch.setattr(video, "_SEEK_AFTER", 0)
    decoded.clear()
    _check(path, frames, [110, 3, 110])
    assert sum(decoded) == 111
    assert passes == [True]  # no seek tried: the index was unusable from the first packet


def test_disagreeing_decode_falls_back(videos, passes, monkeypatch):
    """A frame lost after a seek (the decoder disagreeing with the packets) is noticed: the
    frames not yet given are decoded again from the start."""
    path, frames, _ = videos["h264"]
    monkeypatch.setattr(video, "_SEEK_AFTER", 20)
    decode, calls = video._decoded, []

    def losing(packet):
        out = decode(packet)
        calls.append(len(out))
        return out[1:] if len(calls) == 40 else out  # once, well after the first seek

    monkeypatch.setattr(video, "_decoded", losing)
    _check(path, frames, [2, 100, *range(101, 140)])
    assert passes == [True, False]
    assert sum(calls) > 140  # the second pass, from the start


def test_negative_indices_are_no_frames(videos, decoded):
    path, frames, _ = videos["h264"]
    _check(path, frames, [-1, 5, -300])
    assert sum(decoded) == 6
    assert list(video.iter_frames_at(path, [-2])) == [] and sum(decoded) == 6  # nothing opened either


def test_missing_file_is_an_input_error(tmp_path):
    with pytest.raises(video.InputError, match="not found"):
        list(video.iter_frames_at(tmp_path / "none.mp4", [400]))
