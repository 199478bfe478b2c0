"""Textures: materials, images read from disk, mip pyramids and OpenGL's sampling rules.

This module owns texture data on the CPU side, in plain numpy (Pillow is
imported inside the functions that read images, so ``surfcli plot`` without
``--texture`` never loads it):

* :class:`Material` -- a name, an RGBA colour factor and an optional texture,
  one per part of a mesh file (``Mesh.materials``, ``Mesh.face_material``);
* :class:`Texture` -- an RGBA uint8 image, row 0 at the top as stored in the file;
* :func:`load_image` -- any image Pillow reads, refused from its header
  (before decoding) when it would not fit the memory budget;
* :func:`pyramid` -- the 2x2 box-filtered mip levels, down to 1x1;
* :func:`sample_reference` -- OpenGL's GL_NEAREST, GL_LINEAR and
  GL_LINEAR_MIPMAP_LINEAR with GL_REPEAT or GL_CLAMP_TO_EDGE, written for
  reading, against which the sampling kernel is tested.

Texture coordinates (s, t) follow OBJ and OpenGL: (0, 0) is the bottom-left
corner of the image, t grows upwards, texel centres lie at ((i + 0.5) / w,
(j + 0.5) / h) with j counted from the bottom.  In image rows (row 0 = top),
a point (s, t) lies at column x = s w - 0.5 and row y = (1 - t) h - 0.5,
counted in texel centres.  Texels are used as stored (no sRGB decoding).
"""

from __future__ import annotations

import math
import os
import stat
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FILTERS = ("nearest", "bilinear", "trilinear")
WRAPS = ("repeat", "clamp")


class TextureError(ValueError):
    """An image that cannot be used as a texture.

    ``str(error)`` is one line, "texture NAME <reason>[; hint]"; ``name``,
    ``reason`` and ``hint`` hold the parts, so that a mesh file's loader can
    word its warning around them.
    """

    def __init__(self, name: str, reason: str, hint: str = ""):
        self.name, self.reason, self.hint = name, reason, hint
        super().__init__(f"texture {name} {reason}" + (f"; {hint}" if hint else ""))


# --------------------------------------------------------------------------
# materials and textures

@dataclass(eq=False)
class Texture:
    """An image to sample.

    image  : (h, w, 4) uint8 RGBA, C-contiguous, row 0 = the top of the image as stored
    source : the file it came from, or "embedded" (inside a GLB file)
    """

    image: np.ndarray
    source: str = "embedded"

    def __post_init__(self):
        image = np.asarray(self.image)
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 4 \
                or image.shape[0] < 1 or image.shape[1] < 1:
            raise ValueError(f"a texture image must be (h, w, 4) uint8 RGBA, got {image.dtype} {image.shape}")
        self.image = np.ascontiguousarray(image)
        self.source = str(self.source)

    @property
    def width(self) -> int:
        return int(self.image.shape[1])

    @property
    def has_alpha(self) -> bool:
        """Whether any texel is less than opaque (computed once)."""
        cached = self.__dict__.get("_has_alpha")
        if cached is None:
            cached = self.__dict__["_has_alpha"] = bool((self.image[:, :, 3] < 255).any())
        return cached

    @property
    def height(self) -> int:
        return int(self.image.shape[0])

    def pyramid(self) -> "Pyramid":
        """The mip pyramid of this texture (see :func:`pyramid`), built on first use and kept
        (the image is not to be changed in place afterwards)."""
        cached = self.__dict__.get("_pyramid")
        if cached is None:
            cached = self.__dict__["_pyramid"] = pyramid(self)
        return cached


@dataclass(eq=False)
class Material:
    """What a part of a mesh is made of.

    name    : the file's name for it (MTL ``newmtl``, glTF material name), "" if none
    color   : (4,) float64 RGBA factor in 0..1 that multiplies the texels: MTL ``Kd``
              with ``d`` as alpha, glTF ``baseColorFactor``
    texture : the base colour texture (MTL ``map_Kd``, glTF ``baseColorTexture``) or None
    alpha_mode : how the alpha is drawn (glTF ``alphaMode``): "OPAQUE" (ignored), "BLEND"
              (the colour's alpha times the texture's is the opacity; an MTL ``d`` or ``Tr``
              below 1 gives "BLEND" with the colour's alpha alone) or "MASK" (a cut-out:
              opaque where that alpha reaches ``alpha_cutoff``, absent elsewhere)
    alpha_cutoff : the cut-out's threshold (glTF ``alphaCutoff``, default 0.5)
    texture_alpha : whether the texture's alpha multiplies the opacity (glTF BLEND and MASK)
    """

    name: str = ""
    color: np.ndarray = (1.0, 1.0, 1.0, 1.0)
    texture: Texture | None = None
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    texture_alpha: bool = False

    def __post_init__(self):
        color = np.array(self.color, dtype=np.float64).reshape(-1)
        if color.shape == (3,):
            color = np.append(color, 1.0)
        if color.shape != (4,) or not np.isfinite(color).all() or (color < 0).any() or (color > 1).any():
            raise ValueError(f"a material colour must be 3 or 4 numbers in 0..1, got {self.color!r}")
        self.color = color
        self.name = str(self.name)
        mode = str(self.alpha_mode).upper()
        if mode not in ("OPAQUE", "BLEND", "MASK"):
            raise ValueError(f"a material's alpha mode must be OPAQUE, BLEND or MASK, got {self.alpha_mode!r}")
        self.alpha_mode = mode
        cutoff = float(self.alpha_cutoff)
        self.alpha_cutoff = cutoff if math.isfinite(cutoff) else 0.5
        self.texture_alpha = bool(self.texture_alpha)
        if self.texture is not None and not isinstance(self.texture, Texture):
            raise TypeError(f"a material's texture must be a Texture or None, got {type(self.texture).__name__}")

    def opacity_row(self) -> tuple[float, float, float]:
        """(alpha, cutoff, texture alpha) as the kernels read them (see
        :func:`surfcli.kernels.blend._fragment_colors`): the alpha drawn (1 for OPAQUE), the
        cut-out's threshold (-1: not a cut-out), 1.0 when the texture's alpha counts."""
        alpha = 1.0 if self.alpha_mode == "OPAQUE" else float(self.color[3])
        cutoff = self.alpha_cutoff if self.alpha_mode == "MASK" else -1.0
        tex = 1.0 if (self.texture_alpha and self.alpha_mode != "OPAQUE" and self.texture is not None
                      and self.texture.has_alpha) else 0.0
        return alpha, cutoff, tex

    @property
    def transparent(self) -> bool:
        """Whether faces of this material can be other than opaque."""
        alpha, cutoff, tex = self.opacity_row()
        return alpha < 1.0 or cutoff >= 0.0 or tex > 0.0


# --------------------------------------------------------------------------
# the mip pyramid

@dataclass(eq=False)
class Pyramid:
    """Every mip level of a texture in one array.

    texels : (N, 4) uint8, the levels one after the other, each row-major with row 0 = top
    levels : (L, 3) int64, one row per level: (offset of its first texel in texels, width, height)

    Texel (column i, row j) of level k is ``texels[levels[k, 0] + j * levels[k, 1] + i]``.
    """

    texels: np.ndarray
    levels: np.ndarray

    def level(self, k: int) -> np.ndarray:
        """(h_k, w_k, 4) uint8 view of level k."""
        offset, w, h = (int(x) for x in self.levels[k])
        return self.texels[offset:offset + w * h].reshape(h, w, 4)


def level_sizes(width: int, height: int) -> list[tuple[int, int]]:
    """[(w, h), ...] of every mip level, OpenGL's: level k+1 is max(1, w // 2) x max(1, h // 2), down to 1x1."""
    w, h = int(width), int(height)
    if w < 1 or h < 1:
        raise ValueError(f"a texture needs at least one pixel, got {width}x{height}")
    sizes = [(w, h)]
    while (w, h) != (1, 1):
        w, h = max(1, w // 2), max(1, h // 2)
        sizes.append((w, h))
    return sizes


def texture_bytes(width: int, height: int) -> int:
    """Bytes that a texture of this size holds during a render: the RGBA image and its pyramid
    (all levels, level 0 included), 4 bytes a texel.  Decoding's transient copies are not counted."""
    return 4 * (int(width) * int(height) + sum(w * h for w, h in level_sizes(width, height)))


def pyramid(texture: Texture | np.ndarray) -> Pyramid:
    """The mip pyramid of a texture (or of an (h, w, 4) uint8 image).

    Level 0 is the image.  Level k+1 is the 2x2 box filter of level k, of
    size max(1, w // 2) x max(1, h // 2): texel (i, j) is the mean of texels
    (2i, 2j), (2i+1, 2j), (2i, 2j+1), (2i+1, 2j+1), rounded to nearest
    (0.5 added before truncating), so where a size is odd its last row or
    column is left out; where a size is already 1, the mean is of the two
    neighbours along the other axis.  Down to 1x1.
    """
    image = texture.image if isinstance(texture, Texture) else Texture(texture).image
    sizes = level_sizes(image.shape[1], image.shape[0])
    counts = [w * h for w, h in sizes]
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    texels = np.empty((sum(counts), 4), dtype=np.uint8)
    levels = np.array([(off, w, h) for off, (w, h) in zip(offsets, sizes)], dtype=np.int64).reshape(-1, 3)

    def view(k):
        w, h = sizes[k]
        return texels[offsets[k]:offsets[k] + w * h].reshape(h, w, 4)

    view(0)[...] = image
    for k in range(1, len(sizes)):
        src, (w2, h2) = view(k - 1), sizes[k]
        w, h = sizes[k - 1]
        if w > 1 and h > 1:                   # 2x2 boxes
            acc = src[0:2 * h2:2, 0:2 * w2:2].astype(np.uint16)
            acc += src[0:2 * h2:2, 1:2 * w2:2]
            acc += src[1:2 * h2:2, 0:2 * w2:2]
            acc += src[1:2 * h2:2, 1:2 * w2:2]
            acc += 2                          # mean + 0.5, truncated: (sum + 2) // 4
            acc >>= 2
        elif w > 1:                           # one row: pairs of columns
            acc = src[:, 0:2 * w2:2].astype(np.uint16)
            acc += src[:, 1:2 * w2:2]
            acc += 1
            acc >>= 1
        else:                                 # one column: pairs of rows
            acc = src[0:2 * h2:2, :].astype(np.uint16)
            acc += src[1:2 * h2:2, :]
            acc += 1
            acc >>= 1
        np.copyto(view(k), acc, casting="unsafe")      # values are 0..255
    return Pyramid(texels, levels)


# --------------------------------------------------------------------------
# reading images

def check_size(name: str, width: int, height: int, max_bytes: int | None) -> None:
    """TextureError when a width x height texture would not fit in max_bytes (see :func:`texture_bytes`)."""
    from .render import DEFAULT_MEMORY_BUDGET, format_bytes
    budget = DEFAULT_MEMORY_BUDGET if max_bytes is None else int(max_bytes)
    need = texture_bytes(width, height)
    if need > budget:
        raise TextureError(name, f"is {width}x{height} pixels, which needs about {format_bytes(need)}, "
                                 f"over the memory budget of {format_bytes(budget)}",
                           "raise it with --max-memory")


def load_image(path, max_bytes: int | None = None, name: str | None = None) -> Texture:
    """Read an image file into a :class:`Texture` (RGBA uint8, row 0 = top).

    The size is read from the header first, and an image whose texture
    (:func:`texture_bytes`) would exceed ``max_bytes`` (None: the renderer's default budget, surfcli.render.DEFAULT_MEMORY_BUDGET)
    is refused before it is decoded.  Every mode Pillow knows becomes RGBA
    (see :func:`from_pil`).  ``name`` is how messages name the file (default:
    the path).  Every failure -- missing, not a regular file, not an image,
    truncated, too large, a decompression bomb -- is a :class:`TextureError`
    (a ValueError) with a one-line message.
    """
    name = str(path) if name is None else str(name)
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise TextureError(name, "is missing") from None
    except NotADirectoryError:
        raise TextureError(name, "is missing") from None
    except OSError as exc:
        raise TextureError(name, f"cannot be read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise TextureError(name, "is a folder, not an image")
    if not stat.S_ISREG(st.st_mode):
        raise TextureError(name, "is not a regular file")
    from PIL import Image

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)     # the budget decides
            with Image.open(p) as image:
                return from_pil(image, name, max_bytes, source=str(p))
    except TextureError:
        raise
    except Image.DecompressionBombError as exc:
        raise TextureError(name, f"is too large to read ({_one_line(exc)})") from None
    except PermissionError:
        raise TextureError(name, "cannot be read (permission denied)") from None
    except Exception as exc:      # Pillow's UnidentifiedImageError, truncated data, bad chunks...
        raise TextureError(name, f"cannot be read as an image ({_one_line(exc)})") from None


def from_pil(image, name: str, max_bytes: int | None = None, source: str = "embedded") -> Texture:
    """A :class:`Texture` from a Pillow image that may not be decoded yet.

    The size is checked against ``max_bytes`` (:func:`check_size`) before
    the pixels are touched.  Modes: 16-bit and 32-bit integer grey
    (``I;16*``, ``I``) are scaled from 0..65535 to 0..255 (clipped), float
    grey (``F``) from 0..1 (clipped); everything else (1, L, LA, P, PA, RGB,
    RGBA, RGBX, CMYK, YCbCr...) is Pillow's conversion to RGBA, palette
    transparency included.  Only the first frame of an animation is read.
    Errors other than the size propagate as Pillow raises them.
    """
    width, height = (int(x) for x in image.size)
    check_size(name, width, height, max_bytes)
    from PIL import Image

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Image.DecompressionBombWarning)
        image.load()
        mode = image.mode
        if mode.startswith("I") or mode == "F":
            grey = np.asarray(image)
            if mode == "F":
                grey8 = np.rint(np.clip(np.nan_to_num(grey.astype(np.float64)), 0.0, 1.0) * 255.0)
            else:
                wide = np.clip(grey.astype(np.int64), 0, 65535)
                grey8 = (wide * 255 + 32767) // 65535                  # round to nearest
            rgba = np.empty((height, width, 4), dtype=np.uint8)
            rgba[..., :3] = grey8.reshape(height, width, 1)
            rgba[..., 3] = 255
        else:
            if mode != "RGBA":
                try:
                    image = image.convert("RGBA")
                except ValueError:                                       # no direct conversion
                    image = image.convert("RGB").convert("RGBA")
            rgba = np.array(image, dtype=np.uint8)
    if rgba.shape != (height, width, 4):
        raise ValueError(f"decoded to an array of shape {rgba.shape}")
    return Texture(rgba, source)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 160 else text[:157] + "..."


# --------------------------------------------------------------------------
# OpenGL's sampling, the reference

def sample_reference(pyramid: Pyramid, s, t, filter: str, wrap: str,
                     dsdx=0.0, dtdx=0.0, dsdy=0.0, dtdy=0.0) -> np.ndarray:
    """(k, 4) float64 texels in 0..1 (texel / 255) at texture coordinates (s, t), sampled as OpenGL does.

    s, t : arrays (any shape, broadcast together, flattened to k samples), OBJ
        convention: t up; must be finite.
    filter : "nearest" (GL_NEAREST on level 0), "bilinear" (GL_LINEAR on
        level 0) or "trilinear" (GL_LINEAR_MIPMAP_LINEAR, below).
    wrap : "repeat" (GL_REPEAT: a texel index is taken modulo the level's
        size) or "clamp" (GL_CLAMP_TO_EDGE: clamped to 0..size - 1); applied
        to the nearest texel and to each of the four bilinear neighbours.
    dsdx, dtdx, dsdy, dtdy : the derivatives of s and t along the screen's x
        and y, in texture-coordinate units per sample step (the distance
        between neighbouring samples of the supersampled grid); broadcast
        like s.  Only "trilinear" uses them.

    In a level of size w x h, (s, t) lies at column x = s w - 0.5 and row
    y = (1 - t) h - 0.5 of the image (row 0 = top), counted in texel centres.
    GL_NEAREST takes texel (floor(s w), floor((1 - t) h)).  GL_LINEAR takes
    i0 = floor(x), j0 = floor(y), a = x - i0, b = y - j0 and blends texels
    (i0, j0), (i0+1, j0), (i0, j0+1), (i0+1, j0+1) with weights
    (1-a)(1-b), a(1-b), (1-a)b, ab.  GL_LINEAR_MIPMAP_LINEAR: with w0 x h0
    the size of level 0, rho = max(hypot(dsdx w0, dtdx h0), hypot(dsdy w0,
    dtdy h0)) and lambda = log2(rho); lambda <= 0 (magnification) is
    GL_LINEAR on level 0; otherwise d = min(lambda, L - 1) and the GL_LINEAR
    samples of levels floor(d) and min(floor(d) + 1, L - 1) are blended by
    d - floor(d).
    """
    if filter not in FILTERS:
        raise ValueError(f"unknown texture filter {filter!r} (use {', '.join(FILTERS)})")
    if wrap not in WRAPS:
        raise ValueError(f"unknown texture wrap {wrap!r} (use {', '.join(WRAPS)})")
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (s, t, dsdx, dtdx, dsdy, dtdy)))
    s, t, dsdx, dtdx, dsdy, dtdy = (a.reshape(-1) for a in arrays)
    if not (np.isfinite(s).all() and np.isfinite(t).all()):
        raise ValueError("texture coordinates must be finite")
    texels = np.asarray(pyramid.texels)
    levels = np.asarray(pyramid.levels, dtype=np.int64).reshape(-1, 3)
    base = np.zeros(len(s), dtype=np.int64)                       # level 0 for every sample

    if filter == "nearest":
        return _nearest(texels, levels, base, s, t, wrap)
    if filter == "bilinear":
        return _linear(texels, levels, base, s, t, wrap)

    w0, h0 = float(levels[0, 1]), float(levels[0, 2])
    rho = np.maximum(np.hypot(dsdx * w0, dtdx * h0), np.hypot(dsdy * w0, dtdy * h0))
    if not np.isfinite(rho).all():
        raise ValueError("texture coordinate derivatives must be finite")
    with np.errstate(divide="ignore"):
        lam = np.log2(rho)                                        # -inf where rho = 0
    top = len(levels) - 1
    minified = lam > 0                                            # else magnified: GL_LINEAR on level 0
    d = np.where(minified, np.minimum(lam, top), 0.0)
    d1 = np.floor(d).astype(np.int64)
    d2 = np.where(minified, np.minimum(d1 + 1, top), 0)
    frac = d - d1
    first = _linear(texels, levels, d1, s, t, wrap)
    second = _linear(texels, levels, d2, s, t, wrap)
    return (1.0 - frac)[:, None] * first + frac[:, None] * second


def _wrap(index: np.ndarray, size: np.ndarray, wrap: str) -> np.ndarray:
    if wrap == "repeat":
        return np.mod(index, size)                                # numpy's mod: 0..size-1 also for negatives
    return np.clip(index, 0, size - 1)


def _fetch(texels, levels, level, i, j) -> np.ndarray:
    """(k, 4) float64 texels (column i, row j from the top) of the given levels, in 0..1."""
    offset, w = levels[level, 0], levels[level, 1]
    return texels[offset + j * w + i].astype(np.float64) / 255.0


def _nearest(texels, levels, level, s, t, wrap) -> np.ndarray:
    w, h = levels[level, 1], levels[level, 2]
    i = _wrap(np.floor(s * w).astype(np.int64), w, wrap)
    j = _wrap(np.floor((1.0 - t) * h).astype(np.int64), h, wrap)
    return _fetch(texels, levels, level, i, j)


def _linear(texels, levels, level, s, t, wrap) -> np.ndarray:
    w, h = levels[level, 1], levels[level, 2]
    x = s * w - 0.5
    y = (1.0 - t) * h - 0.5
    i0f, j0f = np.floor(x), np.floor(y)
    a = (x - i0f)[:, None]
    b = (y - j0f)[:, None]
    i0, j0 = i0f.astype(np.int64), j0f.astype(np.int64)
    i1, j1 = _wrap(i0 + 1, w, wrap), _wrap(j0 + 1, h, wrap)
    i0, j0 = _wrap(i0, w, wrap), _wrap(j0, h, wrap)
    return ((1 - a) * (1 - b) * _fetch(texels, levels, level, i0, j0)
            + a * (1 - b) * _fetch(texels, levels, level, i1, j0)
            + (1 - a) * b * _fetch(texels, levels, level, i0, j1)
            + a * b * _fetch(texels, levels, level, i1, j1))
