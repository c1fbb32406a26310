"""Reading and writing episode / demonstration videos with PyAV.

WebM (VP9, falling back to VP8) is the default because Something-Something v2 ships as VP9 WebM, so
our demonstration videos and the real set go through the same decoder. ``.mp4`` files get H.264.
Encoding uses libvpx's realtime settings: about 1 ms a 160x120 frame here (the default "good"
deadline is ~15x slower for no visible gain on these clips) at a quality (CRF 20) that keeps the
mean absolute pixel error of a synthetic clip under 2 / 255.

Every decode failure (missing file, garbage bytes, truncated file, no video stream, no frames)
surfaces as one exception type, :class:`VideoDecodeError`, so a data loader can skip the video and
name it instead of crashing mid-epoch.
"""
from __future__ import annotations

import os
import tempfile
from fractions import Fraction
from pathlib import Path

import numpy as np

try:  # PyAV is a hard dependency of the package; the import error should say so clearly.
    import av
except ModuleNotFoundError as exc:  # pragma: no cover - depends on the environment
    raise ModuleNotFoundError("concept2robot.demos.video_io needs PyAV (pip install av)", name="av") from exc

__all__ = ["VideoDecodeError", "write_video", "read_video", "video_info"]

# extension -> (container format, codecs to try in order, encoder options per codec)
_FORMATS: dict[str, tuple[str, tuple[str, ...]]] = {
    ".webm": ("webm", ("libvpx-vp9", "libvpx")),
    ".mkv": ("matroska", ("libvpx-vp9", "libvpx", "libx264")),
    ".mp4": ("mp4", ("libx264", "mpeg4")),
}
_OPTIONS: dict[str, dict[str, str]] = {
    "libvpx-vp9": {"deadline": "realtime", "cpu-used": "8", "crf": "20", "b": "0", "row-mt": "1"},
    "libvpx": {"deadline": "realtime", "cpu-used": "8", "crf": "10", "b": "2M"},
    "libx264": {"preset": "veryfast", "crf": "18"},
    "mpeg4": {"qscale": "2"},
}
_usable_codecs: dict[str, bool] = {}


class VideoDecodeError(ValueError):
    """A video that cannot be read; ``path`` and ``reason`` say which and why."""

    def __init__(self, path: str | os.PathLike, reason: str):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"cannot decode video {self.path}: {reason}")

    def __reduce__(self):  # keep the two-argument constructor picklable (DataLoader workers)
        return (type(self), (self.path, self.reason))


def _codec_usable(name: str) -> bool:
    if name not in _usable_codecs:
        try:
            av.codec.Codec(name, "w")
            _usable_codecs[name] = True
        except Exception:  # unknown codec or not compiled into this FFmpeg
            _usable_codecs[name] = False
    return _usable_codecs[name]


def _check_frames(frames: np.ndarray) -> np.ndarray:
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"frames must be (K, H, W, 3), got shape {frames.shape}")
    if frames.shape[0] == 0:
        raise ValueError("cannot write a video with no frames")
    if frames.dtype != np.uint8:
        raise ValueError(f"frames must be uint8, got {frames.dtype}")
    h, w = frames.shape[1:3]
    if h % 2 or w % 2:  # yuv420p subsamples chroma by 2 in both directions
        raise ValueError(f"frame height and width must be even for yuv420p video, got {h}x{w}")
    return np.ascontiguousarray(frames)


def write_video(path: str | os.PathLike, frames: np.ndarray, fps: float = 12.0, codec: str | None = None) -> Path:
    """Write ``frames`` (K, H, W, 3) uint8 RGB to ``path``; the extension picks the container.

    The file is written to a temporary name in the same folder and renamed into place, so a crash
    never leaves a half-written video under the final name (a resumable writer relies on that).
    Returns the path.
    """
    path = Path(path)
    frames = _check_frames(frames)
    ext = path.suffix.lower()
    if ext not in _FORMATS:
        raise ValueError(f"unsupported video extension {ext!r} for {path}; use one of {sorted(_FORMATS)}")
    fmt, candidates = _FORMATS[ext]
    if codec is not None:
        candidates = (codec,)
    usable = [c for c in candidates if _codec_usable(c)]
    if not usable:
        raise RuntimeError(f"no encoder for {ext} available in this FFmpeg build (tried {', '.join(candidates)})")
    codec_name = usable[0]
    rate = Fraction(fps).limit_denominator(1000)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=ext + ".part", dir=path.parent)
    os.close(fd)
    try:
        with av.open(tmp, mode="w", format=fmt) as container:
            stream = container.add_stream(codec_name, rate=rate, options=dict(_OPTIONS.get(codec_name, {})))
            stream.width = int(frames.shape[2])
            stream.height = int(frames.shape[1])
            stream.pix_fmt = "yuv420p"
            for i, image in enumerate(frames):
                frame = av.VideoFrame.from_ndarray(image, format="rgb24")
                frame.pts = i
                frame.time_base = 1 / rate
                for packet in stream.encode(frame):
                    container.mux(packet)
            for packet in stream.encode():  # flush the encoder's delayed frames
                container.mux(packet)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def read_video(path: str | os.PathLike, max_frames: int | None = None, strict: bool = True) -> np.ndarray:
    """Decode all frames (or the first ``max_frames``) of a video as a (K, H, W, 3) uint8 RGB array.

    Raises :class:`VideoDecodeError` for a missing, unreadable or empty video. With ``strict``, a
    file that decodes to less than half the frames its header's duration promises is reported as
    truncated (a cut-off WebM otherwise decodes silently to its first frame or two).
    """
    path = Path(path)
    if not path.is_file():
        raise VideoDecodeError(path, "file not found")
    frames: list[np.ndarray] = []
    expected = None
    try:
        with av.open(str(path), mode="r") as container:
            if not container.streams.video:
                raise VideoDecodeError(path, "no video stream")
            stream = container.streams.video[0]
            if container.duration and stream.average_rate:
                expected = container.duration / 1e6 * float(stream.average_rate)
            for frame in container.decode(stream):
                # threads=1: swscale slice threads deadlock in DataLoader workers forked from a
                # process that already decoded (and 160x120 frames gain nothing from them)
                frames.append(frame.to_ndarray(format="rgb24", threads=1))
                if max_frames is not None and len(frames) >= max_frames:
                    break
    except VideoDecodeError:
        raise
    except (av.FFmpegError, OSError, ValueError, EOFError) as exc:
        raise VideoDecodeError(path, f"{type(exc).__name__}: {exc}") from exc
    if not frames:
        raise VideoDecodeError(path, "no decodable frames (empty or truncated file)")
    if strict and max_frames is None and expected is not None and len(frames) < 0.5 * expected:
        raise VideoDecodeError(path, f"truncated: decoded {len(frames)} of about {expected:.0f} frames")
    shapes = {f.shape for f in frames}
    if len(shapes) != 1:
        raise VideoDecodeError(path, f"frame size changes within the video: {sorted(shapes)}")
    return np.stack(frames)


def video_info(path: str | os.PathLike) -> dict:
    """Container-level facts (codec, size, frame rate, frame count if known) without decoding frames."""
    path = Path(path)
    if not path.is_file():
        raise VideoDecodeError(path, "file not found")
    try:
        with av.open(str(path), mode="r") as container:
            if not container.streams.video:
                raise VideoDecodeError(path, "no video stream")
            stream = container.streams.video[0]
            return {
                "codec": stream.codec_context.name,
                "width": stream.codec_context.width,
                "height": stream.codec_context.height,
                "fps": float(stream.average_rate) if stream.average_rate else None,
                "frames": int(stream.frames) or None,
            }
    except VideoDecodeError:
        raise
    except (av.FFmpegError, OSError, ValueError) as exc:
        raise VideoDecodeError(path, f"{type(exc).__name__}: {exc}") from exc
