"""Turntables: one prepared scene drawn from N azimuths around it, written as an animation.

Frame i is the view at ``azimuth + 360 i / N`` and the settings' elevation.  The framing holds for
the whole orbit: without axes every frame shares one projection window that fits the object at
every azimuth (:class:`surfcli.camera.Orbit`); with axes each frame is laid out as usual but at one
scale and font, the smallest of the frames' own fits, so nothing changes size or is cut off.

The output's extension picks the format: ``.gif`` (loops forever, one global palette, dithered),
``.webp`` and ``.apng`` (animated, Pillow), ``.mp4`` and ``.webm`` (imageio-ffmpeg, the
``surfcli[video]`` extra), or a template with ``{index}`` such as ``frames/{index:04d}.png``: one
image per frame.  Every file is written to a temporary file in its folder and renamed at the end.
"""

from __future__ import annotations

import os
import string
import sys
import tempfile
from pathlib import Path

import numpy as np

from .output import (IMAGE_FORMATS, OutputError, Staged, _atomic_write, _new_file_mode, check_output_path,
                     write_image)

ANIMATION_FORMATS = (".gif", ".webp", ".apng", ".mp4", ".webm")
VIDEO_FORMATS = (".mp4", ".webm")
PILLOW_FORMATS = (".gif", ".webp", ".apng")
MAX_FRAMES = 10_000
DEFAULT_FRAMES = 36
DEFAULT_FPS = 24.0
MAX_FPS = 1000.0
GIF_SAMPLE_FRAMES = 12            # frames the GIF's palette is built from (evenly spaced)
VIDEO_EXTRA = 'pip install "surfcli[video]"'


def check_frames(frames) -> int:
    """The frame count, a whole number 1..MAX_FRAMES (ValueError otherwise)."""
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)):
        raise ValueError(f"the frame count must be a whole number, got {frames!r}")
    n = int(frames)
    if not 1 <= n <= MAX_FRAMES:
        raise ValueError(f"the frame count must be from 1 to {MAX_FRAMES}, got {n}")
    return n


def check_fps(fps) -> float:
    if isinstance(fps, bool) or not isinstance(fps, (int, float, np.integer, np.floating)):
        raise ValueError(f"fps must be a number, got {fps!r}")
    x = float(fps)
    if not 0 < x <= MAX_FPS:
        raise ValueError(f"fps must be above 0 and at most {MAX_FPS:g}, got {fps!r}")
    return x


def is_template(path) -> bool:
    return "{" in str(path)


def frame_path(template, index: int) -> Path:
    return Path(str(template).format(index=index))


def check_path(path, frames: int = 1) -> Path:
    """Validate an animation's output path (or frame template) before rendering; OutputError if bad.

    A template names each frame with ``{index}`` (format specs allowed: ``{index:04d}``) and must end
    in an image extension; distinct frames must get distinct names.
    """
    name = str(path)
    if is_template(name):
        try:
            fields = [f for _, f, _, _ in string.Formatter().parse(name) if f is not None]
            first, last = frame_path(name, 0), frame_path(name, max(0, frames - 1))
        except (ValueError, KeyError, IndexError, TypeError) as exc:
            raise OutputError(f"{name}: not a frame template such as frames/{{index:04d}}.png "
                              f"({type(exc).__name__}: {exc})") from None
        if set(fields) != {"index"}:
            raise OutputError(f"{name}: a frame template names the frame with {{index}} only, "
                              "such as frames/{index:04d}.png")
        if frames > 1 and first == last:
            raise OutputError(f"{name}: the template gives every frame the same name")
        check_output_path(first, "image")
        check_output_path(last, "image")
        return Path(name)
    p = Path(name)
    ext = p.suffix.lower()
    if ext not in ANIMATION_FORMATS:
        shown = f"'{p.suffix}'" if p.suffix else "no extension"
        raise OutputError(f"{name}: unsupported animation type ({shown}); supported: "
                          f"{', '.join(ANIMATION_FORMATS)}, or a frame template such as frames/{{index:04d}}.png")
    # the image checks (folder, not a directory), with the extension the checks know
    check_output_path(p if ext in IMAGE_FORMATS else p.with_suffix(".png"), "image")     # the folder's checks
    if p.is_dir():
        raise OutputError(f"{name}: is a directory")
    if ext in VIDEO_FORMATS:
        video_backend()
    return p


def video_backend():
    """imageio_ffmpeg, or an OutputError naming the extra that installs it."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise OutputError(f"writing .mp4 and .webm needs imageio-ffmpeg: {VIDEO_EXTRA}") from None
    return imageio_ffmpeg


def alpha_ok(path) -> bool:
    """Whether the output keeps a transparent background (webp, apng, a png/tif/webp template)."""
    from .output import ALPHA_FORMATS
    if is_template(path):
        return frame_path(path, 0).suffix.lower() in ALPHA_FORMATS
    return Path(path).suffix.lower() in (".webp", ".apng")


def held_bytes(path, frames: int, width: int, height: int, channels: int = 3) -> int:
    """Bytes the writer holds: the Pillow formats keep every frame until the end, the others stream."""
    if is_template(path) or Path(path).suffix.lower() in VIDEO_FORMATS:
        return 0
    return frames * width * height * channels


# ---------------------------------------------------------------------------
# the orbit

def orbit(scene, frames: int):
    """The turntable's frames of a prepared :class:`surfcli.render.Scene`, one at a time."""
    from .camera import Orbit, orbit_azimuths
    s = scene.settings
    if s.camera is not None:
        raise ValueError("a turntable moves the camera around the object; it cannot be combined with camera")
    azimuths = orbit_azimuths(s.azimuth, frames)
    if s.axes != "none":
        # each frame's own fit first; then every frame at the smallest scale and font
        from dataclasses import replace
        scan = replace(s, contours=None, contour_labels=False)
        fits = []
        for az in azimuths:
            ov = _overlay(scene, scan, az)
            fits.append((ov.axes.fit, ov.axes.font))
        fit = (min(f[0] for f in fits), min(f[1] for f in fits))
        for az in azimuths:
            yield scene.render(az, axes_fit=fit)
        return
    window = Orbit(scene.mesh.vertices, azimuths, s.elevation, s.fov, s.ortho, s.zoom, used=scene.used)
    for i, az in enumerate(azimuths):
        yield scene.render(az, framing=lambda w, h, i=i: window.camera(i, w, h))


def _overlay(scene, settings, azimuth):
    from dataclasses import replace
    from .overlay import prepare
    from .render import rgb
    st = replace(settings, azimuth=float(azimuth))
    w, h = st.image_size()
    return prepare(scene.mesh, st, scene.used, scene.scale, scene.data_box, w, h, scene.sphere,
                   rgb(st.background))


def progress_bar(frames: int, enabled: bool):
    """A click progress bar on stderr (when enabled), else a no-op with the same interface."""
    if enabled:
        import click
        return click.progressbar(length=frames, label="turntable", file=sys.stderr, show_pos=True, width=30)
    return _NoBar()


class _NoBar:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n):
        pass


# ---------------------------------------------------------------------------
# writers

def open_writer(path, fps: float, frames: int):
    """A writer for path: ``add(rgb)`` each frame, then ``close()`` (or ``abort()`` on failure)."""
    if is_template(path):
        return TemplateWriter(path)
    ext = Path(path).suffix.lower()
    if ext in VIDEO_FORMATS:
        return VideoWriter(Path(path), fps)
    return PillowWriter(Path(path), fps)


class TemplateWriter:
    def __init__(self, template):
        self.template, self.index, self.stage = str(template), 0, Staged()

    def add(self, rgb: np.ndarray) -> None:
        write_image(frame_path(self.template, self.index), rgb, stage=self.stage)
        self.index += 1

    def close(self) -> None:
        self.stage.commit()

    def abort(self) -> None:
        self.stage.abort()


class PillowWriter:
    """GIF, WebP and APNG through Pillow: the frames are held until close()."""

    def __init__(self, path: Path, fps: float):
        self.path, self.fps, self.frames = path, fps, []

    def add(self, rgb: np.ndarray) -> None:
        self.frames.append(np.ascontiguousarray(rgb))

    def abort(self) -> None:
        self.frames = []

    def close(self) -> None:
        from PIL import Image
        ext = self.path.suffix.lower()
        duration = max(1, int(round(1000.0 / self.fps)))
        if ext == ".gif":
            images = gif_frames(self.frames)
            options = dict(format="GIF", loop=0, optimize=False, disposal=1)
        else:
            images = [Image.fromarray(f) for f in self.frames]
            options = (dict(format="WEBP", loop=0, lossless=False, quality=90, method=4) if ext == ".webp"
                       else dict(format="PNG", loop=0, default_image=False))

        def write(f):
            images[0].save(f, save_all=True, append_images=images[1:], duration=duration, **options)

        _atomic_write(self.path, write)
        self.frames = []


def gif_frames(frames: list) -> list:
    """The frames as palette images sharing one palette (built from a sample of them), dithered."""
    from PIL import Image
    n = len(frames)
    picks = sorted({int(round(i * (n - 1) / max(1, GIF_SAMPLE_FRAMES - 1))) for i in range(min(n, GIF_SAMPLE_FRAMES))})
    sample = np.concatenate([frames[i][::2, ::2, :3] for i in picks], axis=0)
    palette = Image.fromarray(np.ascontiguousarray(sample)).quantize(colors=256, method=Image.Quantize.MEDIANCUT,
                                                                      dither=Image.Dither.NONE)
    return [Image.fromarray(np.ascontiguousarray(f[..., :3])).quantize(palette=palette,
                                                                      dither=Image.Dither.FLOYDSTEINBERG)
            for f in frames]


class VideoWriter:
    """mp4 (H.264) and webm (VP9) through imageio-ffmpeg, streamed; odd sizes padded to even."""

    def __init__(self, path: Path, fps: float):
        self.path, self.fps, self.gen, self.tmp = path, fps, None, None

    def _start(self, width: int, height: int) -> None:
        ffmpeg = video_backend()
        folder = self.path.parent if str(self.path.parent) else Path(".")
        try:
            fd, self.tmp = tempfile.mkstemp(dir=folder, prefix=f".{self.path.name}.", suffix=self.path.suffix)
            os.close(fd)
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot create a temporary file ({exc.strerror or exc})") from None
        webm = self.path.suffix.lower() == ".webm"
        self.size = (width + width % 2, height + height % 2)
        self.gen = ffmpeg.write_frames(self.tmp, self.size, fps=self.fps, macro_block_size=1, quality=None,
                                       codec="libvpx-vp9" if webm else "libx264", pix_fmt_out="yuv420p",
                                       output_params=(["-b:v", "0", "-crf", "32", "-row-mt", "1",
                                                       "-deadline", "realtime", "-cpu-used", "8"] if webm
                                                      else ["-crf", "20", "-preset", "fast"]),
                                       ffmpeg_log_level="error")
        self.gen.send(None)

    def add(self, rgb: np.ndarray) -> None:
        h, w = rgb.shape[:2]
        if self.gen is None:
            self._start(w, h)
        a = np.ascontiguousarray(rgb[..., :3])
        if (w, h) != self.size:
            a = np.pad(a, ((0, self.size[1] - h), (0, self.size[0] - w), (0, 0)), mode="edge")
        try:
            self.gen.send(a)
        except (OSError, RuntimeError, StopIteration) as exc:
            self.abort()
            raise OutputError(f"{self.path}: cannot write ({' '.join(str(exc).split())[:200]})") from None

    def close(self) -> None:
        try:
            self.gen.close()
            os.chmod(self.tmp, _new_file_mode(self.path))
            os.replace(self.tmp, self.path)
        except (OSError, RuntimeError) as exc:
            self.abort()
            raise OutputError(f"{self.path}: cannot write ({' '.join(str(exc).split())[:200]})") from None
        self.tmp = None

    def abort(self) -> None:
        if self.gen is not None:
            try:
                self.gen.close()
            except Exception:  # noqa: BLE001 - the encoder may already be gone
                pass
        if self.tmp is not None:
            try:
                os.unlink(self.tmp)
            except OSError:
                pass
            self.tmp = None


def write(path, frames, fps: float = DEFAULT_FPS) -> None:
    """Write frames ((H, W, 3|4) uint8 arrays or Frames) to path (an animation or a frame template)."""
    frames = list(frames)
    p = check_path(path, len(frames))
    writer = open_writer(p, check_fps(fps), len(frames))
    try:
        for f in frames:
            writer.add(getattr(f, "color", f))
    except BaseException:
        writer.abort()
        raise
    writer.close()
