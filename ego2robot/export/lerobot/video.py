"""The dataset's video files: each episode encoded on its own (a keyframe at its start, a single
encoder thread for deterministic output), then its packets copied into
``videos/<key>/chunk-CCC/file-FFF.mp4`` with their timestamps shifted, rolling to the next
file by size (what lerobot's ``concatenate_video_files`` does)."""

from __future__ import annotations

import os
from collections.abc import Iterable
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

from ego2robot.errors import InputError, ShapeError
from ego2robot.export.lerobot.layout import ENCODERS, VIDEO_PATH, VideoSettings, advance
from ego2robot.io.video import X264_PARAMS, yuv420p_frame


def encode_episode(
    path: Path,
    frames: Iterable[np.ndarray],
    rate: Fraction,
    width: int,
    height: int,
    settings: VideoSettings,
    where: str,
) -> tuple[int, np.ndarray]:
    """Encode one episode to ``path`` (pts = frame number, time base 1 / rate).

    Returns the frame count and the (3, 256) per-channel histogram of all its frames.
    """
    encoder = ENCODERS[settings.codec][0]
    # A fixed single thread: encoders' output depends on their thread count (deterministic
    # datasets whatever machine or SLURM allocation wrote them).
    options = {"g": str(settings.gop), "crf": str(settings.crf), "threads": "1"}
    if encoder == "libsvtav1":
        options["preset"] = str(settings.preset) if settings.preset is not None else "12"
        options["svtav1-params"] = "lp=1"
        os.environ.setdefault("SVT_LOG", "1")  # errors only: SVT-AV1 prints a banner per encoder
    elif settings.preset is not None:
        options["preset"] = str(settings.preset)
    if encoder == "libx264":
        options["x264-params"] = X264_PARAMS  # deterministic output (ego2robot.io.video)
    hist = np.zeros(3 * 256, dtype=np.int64)
    offsets = np.array([0, 256, 512], dtype=np.intp)
    count = 0
    with av.open(str(path), mode="w", format="mp4") as container:
        stream = container.add_stream(encoder, rate=rate)
        stream.width, stream.height = width, height
        stream.pix_fmt = settings.pix_fmt
        stream.time_base = 1 / rate
        stream.options = options
        for frame in frames:
            frame = np.asarray(frame)
            if frame.shape != (height, width, 3) or frame.dtype != np.uint8:
                raise ShapeError(f"{where}: frame {count}", f"({height}, {width}, 3) uint8", frame.shape)
            hist += np.bincount((frame.reshape(-1, 3) + offsets).ravel(), minlength=3 * 256)
            video_frame = yuv420p_frame(frame)
            video_frame.pts = count
            for packet in stream.encode(video_frame):
                container.mux(packet)
            count += 1
        if count:
            for packet in stream.encode():
                container.mux(packet)
    return count, hist.reshape(3, 256)


class VideoFiles:
    """Concatenates episode mp4s into videos/<key>/chunk-CCC/file-FFF.mp4 by copying packets."""

    def __init__(self, root: Path, video_key: str, rate: Fraction, limit_mb: float, chunks_size: int) -> None:
        self.root, self.video_key, self.rate = root, video_key, rate
        self.limit_mb, self.chunks_size = limit_mb, chunks_size
        self.chunk_index = self.file_index = 0
        self.container: av.container.OutputContainer | None = None
        self.stream: av.video.stream.VideoStream | None = None
        self.position = 0  # frames in the current file
        self.size_mb = 0.0  # packet bytes in the current file

    def append(self, episode_path: Path, num_frames: int) -> tuple[int, int, float, float]:
        """Add an encoded episode; return (chunk_index, file_index, from_timestamp, to_timestamp)."""
        episode_mb = episode_path.stat().st_size / 2**20
        if self.container is not None and self.size_mb + episode_mb >= self.limit_mb:
            self.close()
            self.chunk_index, self.file_index = advance(self.chunk_index, self.file_index, self.chunks_size)
        if self.container is None:
            path = self.root / VIDEO_PATH.format(
                video_key=self.video_key, chunk_index=self.chunk_index, file_index=self.file_index
            )
            path.parent.mkdir(parents=True, exist_ok=True)
            self.container = av.open(str(path), mode="w", format="mp4", options={"movflags": "faststart"})
            self.stream, self.position, self.size_mb = None, 0, 0.0
        frame_tb = 1 / self.rate
        with av.open(str(episode_path), mode="r") as source:
            src = source.streams.video[0]
            if self.stream is None:
                self.stream = self.container.add_stream_from_template(template=src, opaque=True)
                self.stream.time_base = frame_tb
            for packet in source.demux(src):
                if packet.dts is None:  # the demuxer's flush packet
                    continue
                pts, dts = (Fraction(t) * src.time_base * self.rate for t in (packet.pts, packet.dts))
                if pts.denominator != 1 or dts.denominator != 1:
                    raise InputError(episode_path, f"packet at pts {packet.pts} is not on the {self.rate} fps grid")
                packet.pts, packet.dts = int(pts) + self.position, int(dts) + self.position
                packet.duration = 1
                packet.time_base = frame_tb
                packet.stream = self.stream
                self.container.mux(packet)
        start = self.position
        self.position += num_frames
        self.size_mb += episode_mb
        return self.chunk_index, self.file_index, float(start / self.rate), float(self.position / self.rate)

    def close(self) -> None:
        if self.container is not None:
            self.container.close()
            self.container = None
