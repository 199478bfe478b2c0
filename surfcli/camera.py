"""Cameras: look-at, perspective and orthographic projection, framing, camera JSON.

A :class:`Camera` is two 4x4 row-major float64 matrices and an image size:

* ``view``: world -> eye space.  The eye looks down -Z with +Y up.
* ``projection``: eye -> clip space, OpenGL conventions (NDC in [-1, 1]^3,
  near plane at z = -1).

Pixel (column i, row j), row 0 at the top, is the sample at
NDC x = 2 (i + 0.5) / W - 1, y = 1 - 2 (j + 0.5) / H.

The default camera (:func:`frame`) orbits the object's centre: azimuth and
elevation follow matplotlib's ``view_init`` (the camera sits in direction
(cos el cos az, cos el sin az, sin el) from the centre, world Z up), and the
projection window is fitted tightly around the projected vertices with a small
margin, so the object fills the picture from any angle.
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass

import numpy as np

DEFAULT_AZIMUTH = -60.0
DEFAULT_ELEVATION = 30.0
DEFAULT_FOV = 30.0
MARGIN = 0.06            # fraction of the image left free on each side


class CameraError(ValueError):
    """A camera that cannot be used (bad file, singular matrix...)."""


@dataclass
class Camera:
    width: int
    height: int
    view: np.ndarray          # (4, 4) float64, world -> eye
    projection: np.ndarray    # (4, 4) float64, eye -> clip

    @property
    def aspect(self) -> float:
        return self.width / self.height

    def view_projection(self) -> np.ndarray:
        """(4, 4) float64: world -> clip."""
        return self.projection @ self.view

    def world_to_clip(self, world: np.ndarray) -> np.ndarray:
        """(n, 3) float64 world -> (n, 4) float64 clip coordinates."""
        m = self.view_projection()
        with np.errstate(over="ignore", invalid="ignore"):
            clip = world @ m[:, :3].T
            clip += m[:, 3]
        return clip

    def eye_position(self) -> np.ndarray:
        """(3,) float64: the eye in world space."""
        inv = np.linalg.inv(self.view)
        return inv[:3, 3] / inv[3, 3]

    def eye_depth(self, ndc_z: np.ndarray) -> np.ndarray:
        """(H, W) float32 NDC depth at pixel centres -> distance along the view axis (-z_eye).

        Pixels holding +inf (nothing drawn) stay +inf; a drawn pixel's depth
        beyond float32's range (a scene more than 3.4e38 units away) is
        saturated at the largest float32, so finite depth always means drawn.
        Works for any invertible projection by unprojecting each pixel centre.
        """
        h, w = ndc_z.shape
        out = np.full((h, w), np.inf, dtype=np.float32)
        jj, ii = np.nonzero(np.isfinite(ndc_z))
        if len(jj) == 0:
            return out
        x = 2.0 * (ii + 0.5) / w - 1.0
        y = 1.0 - 2.0 * (jj + 0.5) / h
        z = ndc_z[jj, ii].astype(np.float64)
        inv = np.linalg.inv(self.projection)
        # eye = inv @ (x, y, z, 1); only rows 2 and 3 are needed
        ez = inv[2, 0] * x + inv[2, 1] * y + inv[2, 2] * z + inv[2, 3]
        ew = inv[3, 0] * x + inv[3, 1] * y + inv[3, 2] * z + inv[3, 3]
        limit = float(np.finfo(np.float32).max)
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            out[jj, ii] = np.clip(-ez / ew, -limit, limit).astype(np.float32)
        return out

    def resized(self, width: int, height: int) -> "Camera":
        """The same view and projection drawn into a width x height image of the same aspect ratio.

        The projection maps to normalised device coordinates whatever the
        image size, so only the pixel count changes (preview small, render
        the same view large).  Another aspect ratio would stretch the picture:
        ValueError saying why, with a size that keeps the ratio.
        """
        width, height = int(width), int(height)
        if width < 1 or height < 1:
            raise ValueError(f"image size must be at least 1x1, got {width}x{height}")
        if width * self.height != height * self.width:
            g = math.gcd(self.width, self.height)
            bw, bh = self.width // g, self.height // g
            k = max(1, round(width / bw))
            raise ValueError(
                f"{width}x{height} has another aspect ratio than the camera's {self.width}x{self.height} "
                f"({bw}:{bh}); a camera keeps its view and projection, so only its size can change, "
                f"keeping the ratio (for example {k * bw}x{k * bh})")
        return Camera(width, height, self.view.copy(), self.projection.copy())

    def to_dict(self) -> dict:
        return {"width": int(self.width), "height": int(self.height),
                "view": self.view.tolist(), "projection": self.projection.tolist()}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)

    @classmethod
    def from_dict(cls, data, max_pixels: int | None = None) -> "Camera":
        if not isinstance(data, dict):
            raise CameraError("a camera must be a JSON object with width, height, view and projection")
        missing = [k for k in ("width", "height", "view", "projection") if k not in data]
        if missing:
            raise CameraError(f"missing key{'s' if len(missing) > 1 else ''}: {', '.join(missing)}")
        from .raster import MAX_SIDE
        size = []
        for key in ("width", "height"):
            v = data[key]
            if (isinstance(v, bool) or not isinstance(v, (int, float))
                    or (isinstance(v, float) and not (math.isfinite(v) and v.is_integer()))):
                raise CameraError(f"{key} must be a whole number, got {v!r}")
            if v < 1:
                raise CameraError(f"{key} must be at least 1, got {v!r}")
            if v > MAX_SIDE:
                raise CameraError(f"{key} {int(v)} is over the limit of {MAX_SIDE} pixels")
            size.append(int(v))
        if max_pixels is not None and size[0] * size[1] > max_pixels:
            raise CameraError(f"image size {size[0]}x{size[1]} ({size[0] * size[1]} pixels) exceeds the "
                              f"memory budget ({max_pixels} pixels at most; raise it with --max-memory)")
        view = _matrix(data["view"], "view")
        projection = _matrix(data["projection"], "projection")
        # a world -> eye matrix is affine: last row (0, 0, 0, w), w != 0, and an invertible 3x3 part
        w = view[3, 3]
        if view[3, 0] != 0 or view[3, 1] != 0 or view[3, 2] != 0 or w == 0:
            raise CameraError("view must be a world -> eye transform with last row (0, 0, 0, 1)")
        if w != 1:
            view = view / w
        if not np.isfinite(view).all() or not _invertible(view[:3, :3]):
            raise CameraError("view's 3x3 part is singular")
        # a projection matters only up to scale: bring a tiny or huge one near 1, exactly
        scale = float(np.abs(projection).max())
        if not 2.0 ** -64 <= scale <= 2.0 ** 64:
            projection = np.ldexp(projection, -int(np.round(np.log2(scale))))
        return cls(size[0], size[1], view, projection)

    @classmethod
    def from_json(cls, text: str, max_pixels: int | None = None) -> "Camera":
        text = text.removeprefix("\ufeff")
        try:
            data = json.loads(text)
        except (ValueError, RecursionError) as exc:
            raise CameraError(f"malformed JSON: {exc}") from None
        return cls.from_dict(data, max_pixels)


def _matrix(value, key: str) -> np.ndarray:
    """A finite, invertible 4x4 float64 matrix from JSON data, else CameraError."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or not all(isinstance(row, (list, tuple)) for row in value):
        raise CameraError(f"{key} must be a 4x4 array of numbers (a list of 4 rows)")
    if len(value) != 4 or any(len(row) != 4 for row in value):
        shape = f"{len(value)} rows of " + "/".join(sorted({str(len(r)) for r in value})) if value else "empty"
        raise CameraError(f"{key} must be 4x4, got {shape}")
    for row in value:
        for x in row:
            if isinstance(x, (bool, np.bool_)) or not isinstance(x, numbers.Real):
                raise CameraError(f"{key} must be a 4x4 array of numbers, got {x!r}")
    try:
        m = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise CameraError(f"{key} must be a 4x4 array of numbers") from None
    if not np.isfinite(m).all():
        raise CameraError(f"{key} has non-finite entries")
    if not np.abs(m).max() > 0:
        raise CameraError(f"{key} is singular (all zero)")
    if not _invertible(m):
        raise CameraError(f"{key} is singular (or too close to it to invert)")
    return m


def _invertible(m: np.ndarray) -> bool:
    """Whether a square matrix is safely invertible, judged scale-free (singular values)."""
    scale = float(np.abs(m).max())
    if not (scale > 0 and math.isfinite(scale)):
        return False
    with np.errstate(all="ignore"):
        sv = np.linalg.svd(m / scale, compute_uv=False)
    return bool(np.isfinite(sv).all() and sv[-1] > 1e-12 * sv[0])


def _unit(v: np.ndarray) -> np.ndarray:
    """v / |v|, also where |v|^2 would overflow or underflow (then scaled first)."""
    with np.errstate(over="ignore", under="ignore"):
        n = float(np.linalg.norm(v))
    if not (1e-150 < n < 1e150):
        m = float(np.abs(v).max())
        if m > 0 and math.isfinite(m):
            v = v / m
            n = float(np.linalg.norm(v))
    return v / n


def look_at(eye, target, up) -> np.ndarray:
    """(4, 4) float64 world -> eye matrix for an eye at `eye` looking at `target`."""
    eye = np.asarray(eye, dtype=np.float64)
    f = _unit(np.asarray(target, dtype=np.float64) - eye)
    s = _unit(np.cross(f, up))
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3] = s
    m[1, :3] = u
    m[2, :3] = -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4, 4) float64 OpenGL perspective matrix (gluPerspective)."""
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2)
    return _perspective_window(f / aspect, f, 0.0, 0.0, near, far)


def orthographic(half_width: float, half_height: float, near: float, far: float) -> np.ndarray:
    """(4, 4) float64 OpenGL orthographic matrix for a centred window."""
    return _ortho_window(1.0 / half_width, 1.0 / half_height, 0.0, 0.0, near, far)


def _perspective_window(sx, sy, cx, cy, near, far):
    """NDC x = sx (x_e / -z_e - cx), likewise y; depth near..far -> -1..1."""
    m = np.zeros((4, 4))
    m[0, 0] = sx
    m[0, 2] = sx * cx
    m[1, 1] = sy
    m[1, 2] = sy * cy
    m[2, 2] = -(far + near) / (far - near)
    m[2, 3] = -2.0 * far * near / (far - near)
    if not (math.isfinite(m[2, 2]) and math.isfinite(m[2, 3])):     # huge depths: no overflowing products
        span = far - near
        m[2, 2] = -(far / span + near / span)
        m[2, 3] = -2.0 * near * (far / span)
    m[3, 2] = -1.0
    return m


def _ortho_window(sx, sy, cx, cy, near, far):
    """NDC x = sx (x_e - cx), likewise y; depth near..far -> -1..1."""
    m = np.zeros((4, 4))
    m[0, 0] = sx
    m[0, 3] = -sx * cx
    m[1, 1] = sy
    m[1, 3] = -sy * cy
    m[2, 2] = -2.0 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    if not math.isfinite(m[2, 3]):
        span = far - near
        m[2, 3] = -(far / span + near / span)
    m[3, 3] = 1.0
    return m


def orbit_basis(azimuth: float, elevation: float):
    """(direction from target to eye, camera up), both (3,) float64, world Z up.

    The up vector is the elevation derivative of the direction, so it is well
    defined even looking straight down or up.
    """
    az = math.radians(azimuth)
    el = math.radians(elevation)
    d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    up = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el)])
    return d, up


def bounds(points: np.ndarray, used: np.ndarray | None = None):
    """(lo (3,), hi (3,), radius) of the finite rows of points (k, 3) float64.

    used: (k,) uint8 mask of the rows to consider (default: all).  radius is
    the largest distance from the bbox centre.  Raises CameraError when no
    finite point is left.
    """
    from .kernels import registry
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if used is None:
        used = np.ones(len(pts), dtype=np.uint8)
    out = np.empty(7)
    if registry.get()._bounds(pts, np.ascontiguousarray(used, dtype=np.uint8), out) == 0:
        raise CameraError("nothing to frame: no finite points")
    if not np.isfinite(out).all():
        raise CameraError("the object's extent overflows double precision")
    return out[0:3].copy(), out[3:6].copy(), float(out[6])


def frame(points: np.ndarray, width: int, height: int, azimuth: float = DEFAULT_AZIMUTH,
          elevation: float = DEFAULT_ELEVATION, fov: float = DEFAULT_FOV, ortho: bool = False,
          zoom: float = 1.0, margin: float = MARGIN, used: np.ndarray | None = None) -> Camera:
    """A camera that shows every finite point of `points` (k, 3) float64.

    The eye orbits the centre of the points' bounding box at a distance where
    the bounding sphere fits the field of view; the projection window is then
    fitted (off-centre if need be) to the projected points, and `zoom`
    enlarges the picture about its centre.  used: (k,) uint8 mask of the
    points to show (default: all).
    """
    from .kernels import registry
    pts = np.ascontiguousarray(points, dtype=np.float64)
    used = np.ones(len(pts), dtype=np.uint8) if used is None else np.ascontiguousarray(used, dtype=np.uint8)
    lo, hi, radius = bounds(pts, used)
    center = 0.5 * lo + 0.5 * hi                  # (lo + hi) / 2 could overflow
    scale = float(max(np.abs(lo).max(), np.abs(hi).max()))
    half = 0.5 * hi - 0.5 * lo
    big = float(np.abs(half).max())
    half_diagonal = big * float(np.linalg.norm(half / big)) if big > 0 else 0.0
    if half_diagonal > 0 and not (0 < radius <= half_diagonal * (1 + 1e-9)):
        radius = half_diagonal                    # the kernel's centre overflowed: use the box
    if radius == 0.0:
        radius = max(1.0, scale * 1e-6)
    elif radius < 16 * float(np.spacing(scale)):
        raise CameraError(f"cannot frame the object: it is {2 * radius:.3g} across at coordinates up to "
                          f"{scale:.3g}, too small for double precision to place a camera there "
                          "(move it nearer the origin)")
    direction, up = orbit_basis(azimuth, elevation)
    half_fov = math.radians(fov) / 2
    distance = radius / math.sin(half_fov) if not ortho else 3.0 * radius
    with np.errstate(over="ignore", invalid="ignore"):
        eye = center + direction * distance
    if not (math.isfinite(distance) and np.isfinite(eye).all()):
        raise CameraError(f"cannot frame the object: it is {2 * radius:.3g} across, too large to place a "
                          "camera around it in double precision")
    view = look_at(eye, center, up)
    ext = np.empty(6)
    registry.get()._view_extents(pts, used, view, bool(ortho), ext)
    xmin, xmax, ymin, ymax, dmin, dmax = (float(v) for v in ext)
    cx = 0.5 * (xmin + xmax)
    cy = 0.5 * (ymin + ymax)
    hx = 0.5 * (xmax - xmin)
    hy = 0.5 * (ymax - ymin)
    aspect = width / height
    half_h = max(hy, hx / aspect)
    if half_h <= 0:
        half_h = radius / distance if not ortho else radius
    half_h /= (1.0 - 2.0 * margin)
    half_h /= zoom
    half_w = half_h * aspect
    pad = max(0.02 * (dmax - dmin), 1e-3 * radius)
    near = dmin - pad
    far = dmax + pad
    if ortho:
        proj = _ortho_window(1.0 / half_w, 1.0 / half_h, cx, cy, near, far)
    else:
        near = max(near, 1e-3 * dmin)
        proj = _perspective_window(1.0 / half_w, 1.0 / half_h, cx, cy, near, far)
        if not 2.0 ** -64 <= distance <= 2.0 ** 64:
            # clip w is the eye depth: keep clip coordinates near 1 for a tiny or huge object
            # (an exact power-of-two scale of a homogeneous matrix: the same projection)
            proj = np.ldexp(proj, -int(round(math.log2(distance))))
    if not (np.isfinite(view).all() and np.isfinite(proj).all()):
        raise CameraError(f"cannot frame the object: it is {2 * radius:.3g} across at coordinates up to "
                          f"{scale:.3g}, beyond what double precision can frame")
    return Camera(int(width), int(height), view, proj)


def orbit_azimuths(azimuth: float, frames: int) -> list[float]:
    """The azimuths of a turntable of `frames` frames: azimuth + 360 i / frames, i = 0..frames-1."""
    return [float(azimuth) + 360.0 * i / int(frames) for i in range(int(frames))]


class Orbit:
    """One framing for a whole orbit: cameras at several azimuths (one elevation) that share a
    projection window, so that an object turning on a turntable neither jumps nor gets cut off.

    Each azimuth's eye sits where :func:`frame` puts it (orbiting the bounding box's centre at the
    same distance); the window is the union of every view's projected extent, centred on the orbit's
    axis horizontally (the box's centre stays in the middle of the picture) and on the union of the
    vertical extents, with :func:`frame`'s margin and ``zoom``.
    """

    def __init__(self, points: np.ndarray, azimuths, elevation: float = DEFAULT_ELEVATION,
                 fov: float = DEFAULT_FOV, ortho: bool = False, zoom: float = 1.0, margin: float = MARGIN,
                 used: np.ndarray | None = None):
        from .kernels import registry
        pts = np.ascontiguousarray(points, dtype=np.float64)
        used = np.ones(len(pts), dtype=np.uint8) if used is None else np.ascontiguousarray(used, dtype=np.uint8)
        self.azimuths = [float(a) for a in azimuths]
        if not self.azimuths:
            raise CameraError("an orbit needs at least one azimuth")
        self.ortho, self.zoom, self.margin = bool(ortho), float(zoom), float(margin)
        self.views, exts = [], []
        for az in self.azimuths:
            # frame() places the eye (and checks the object can be framed); its window is replaced
            cam = frame(pts, 1, 1, az, elevation, fov, ortho, zoom, margin, used)
            ext = np.empty(6)
            registry.get()._view_extents(pts, used, cam.view, self.ortho, ext)
            self.views.append((cam.view, cam.projection))
            exts.append(ext)
        e = np.array(exts)
        self.hx = float(np.maximum(np.abs(e[:, 0]), np.abs(e[:, 1])).max())     # about the orbit's axis
        self.ymin, self.ymax = float(e[:, 2].min()), float(e[:, 3].max())
        self.dmin, self.dmax = float(e[:, 4].min()), float(e[:, 5].max())
        lo, hi, self.radius = bounds(pts, used)

    def __len__(self) -> int:
        return len(self.azimuths)

    def camera(self, i: int, width: int, height: int) -> Camera:
        """The camera of frame i for a width x height image."""
        view, proj0 = self.views[i]
        cy = 0.5 * (self.ymin + self.ymax)
        hy = 0.5 * (self.ymax - self.ymin)
        aspect = width / height
        half_h = max(hy, self.hx / aspect)
        if not half_h > 0:
            half_h = 1.0 / abs(proj0[1, 1]) if proj0[1, 1] else 1.0
        half_h /= (1.0 - 2.0 * self.margin)
        half_h /= self.zoom
        half_w = half_h * aspect
        pad = max(0.02 * (self.dmax - self.dmin), 1e-3 * self.radius)
        near, far = self.dmin - pad, self.dmax + pad
        if self.ortho:
            proj = _ortho_window(1.0 / half_w, 1.0 / half_h, 0.0, cy, near, far)
        else:
            near = max(near, 1e-3 * self.dmin)
            proj = _perspective_window(1.0 / half_w, 1.0 / half_h, 0.0, cy, near, far)
            # frame()'s power-of-two rescaling of a tiny or huge object's clip coordinates
            scale = abs(proj0[3, 2])
            if scale != 1.0:
                proj = proj * scale
        if not (np.isfinite(view).all() and np.isfinite(proj).all()):
            raise CameraError("cannot frame the object's orbit in double precision")
        return Camera(int(width), int(height), view.copy(), proj)
