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

    def scaled(self, factor: int) -> "Camera":
        """The same camera for an image `factor` times larger each way."""
        return Camera(self.width * factor, self.height * factor, self.view, self.projection)

    def eye_depth(self, ndc_z: np.ndarray) -> np.ndarray:
        """(H, W) float32 NDC depth at pixel centres -> distance along the view axis (-z_eye).

        Pixels holding +inf (nothing drawn) stay +inf.  Works for any
        invertible projection by unprojecting each pixel centre.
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
        out[jj, ii] = (-ez / ew).astype(np.float32)
        return out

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
        size = []
        for key in ("width", "height"):
            v = data[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or v != int(v) or not math.isfinite(v):
                raise CameraError(f"{key} must be a whole number, got {v!r}")
            if v < 1:
                raise CameraError(f"{key} must be at least 1, got {v!r}")
            size.append(int(v))
        if max_pixels is not None and size[0] * size[1] > max_pixels:
            raise CameraError(f"image size {size[0]}x{size[1]} exceeds the budget of {max_pixels} pixels")
        mats = []
        for key in ("view", "projection"):
            try:
                m = np.array(data[key], dtype=np.float64)
            except (TypeError, ValueError):
                raise CameraError(f"{key} must be a 4x4 array of numbers") from None
            if m.shape != (4, 4):
                raise CameraError(f"{key} must be 4x4, got shape {'x'.join(map(str, m.shape)) or 'scalar'}")
            if not np.isfinite(m).all():
                raise CameraError(f"{key} has non-finite entries")
            if abs(np.linalg.det(m)) < 1e-300 or np.linalg.cond(m) > 1e15:
                raise CameraError(f"{key} is singular")
            mats.append(m)
        return cls(size[0], size[1], mats[0], mats[1])

    @classmethod
    def from_json(cls, text: str, max_pixels: int | None = None) -> "Camera":
        try:
            data = json.loads(text)
        except (ValueError, RecursionError) as exc:
            raise CameraError(f"malformed JSON: {exc}") from None
        return cls.from_dict(data, max_pixels)


def look_at(eye, target, up) -> np.ndarray:
    """(4, 4) float64 world -> eye matrix for an eye at `eye` looking at `target`."""
    eye = np.asarray(eye, dtype=np.float64)
    f = np.asarray(target, dtype=np.float64) - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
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
    center = 0.5 * (lo + hi)
    if radius == 0.0:
        radius = max(1.0, float(np.abs(center).max()) * 1e-6)
    direction, up = orbit_basis(azimuth, elevation)
    half_fov = math.radians(fov) / 2
    distance = radius / math.sin(half_fov) if not ortho else 3.0 * radius
    eye = center + direction * distance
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
    return Camera(int(width), int(height), view, proj)
