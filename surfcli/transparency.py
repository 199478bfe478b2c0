"""Where opacity comes from, which faces are transparent, and the blended render's memory.

A fragment's opacity is the product of (see :func:`surfcli.kernels.blend._fragment_colors`):

* its side's: ``--opacity`` (both sides) and ``--back-opacity`` (the inner side),
  or the alpha of ``--color`` / ``--back-color`` (``#rrggbbaa``) when those are not given;
* the vertex opacity of a file's RGBA vertex colours (PLY ``alpha``), interpolated;
* its material's (a textured or material-coloured mesh): MTL ``d`` (or ``1 - Tr``),
  glTF ``baseColorFactor`` alpha times the texture's alpha under ``alphaMode``
  ``BLEND``; ``MASK`` makes it a cut-out (opaque where the alpha reaches
  ``alphaCutoff``, absent elsewhere); ``OPAQUE`` ignores the alpha, as glTF says.

Faces that can be less than opaque go to the fragment lists of
:mod:`surfcli.kernels.blend`; the rest are drawn by the z-buffer first.  A
transparent background (``--background none``, or a background colour with
alpha) also takes the blended path, which writes the coverage as alpha.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FRAGMENT_BYTES = 4 + 4 + 16 + 8       # a listed fragment: depth, primitive id, colour and opacity, sort index
MIN_LAYERS = 4                        # the budget must leave room for this many layers of one strip of a tile


@dataclass
class Opacity:
    front: float = 1.0                         # the sides' opacities
    back: float = 1.0
    vertex: np.ndarray | None = None           # (n,) float32 per-vertex opacity, or None
    faces: np.ndarray | None = None            # (m,) bool: faces that can be less than opaque (None: none)
    background: float = 1.0                    # the background's opacity (0: --background none)

    @property
    def transparent(self) -> bool:
        return self.faces is not None and bool(self.faces.any())

    @property
    def blended(self) -> bool:
        """Whether the render takes the blended path (fragment lists, or an alpha channel)."""
        return self.transparent or self.background < 1.0


def _alpha(color) -> float | None:
    if color is None or len(color) < 4:
        return None
    return float(color[3])


def opacity(mesh, settings, kind: str, surface: bool = True) -> Opacity:
    """The opacities of a render (see the module docstring); kind: the look's base colour
    (const, vertex, map, texture), surface: False for the hiding fill of line styles."""
    bg = settings.background
    out = Opacity(background=1.0 if bg is None or len(bg) < 4 else float(bg[3]))
    if not surface:
        return out
    color_alpha = _alpha(settings.color)
    front = settings.opacity if settings.opacity is not None else (color_alpha if color_alpha is not None else 1.0)
    if settings.back_opacity is not None:
        back = settings.back_opacity
    elif settings.opacity is None and _alpha(settings.back_color) is not None:
        back = _alpha(settings.back_color)
    else:
        back = front
    out.front, out.back = float(front), float(back)
    m = mesh.n_faces
    faces = np.zeros(m, dtype=bool)
    if out.front < 1.0 or out.back < 1.0:
        faces[:] = True
    if settings.color is None and mesh.colors is not None and kind in ("vertex", "const"):
        a = mesh.colors[:, 3]
        if (a < 255).any():
            out.vertex = (a.astype(np.float32) / np.float32(255.0))
            faces |= (a[mesh.faces] < 255).any(axis=1)
    if kind == "texture" and settings.color is None and mesh.materials and not (
            settings.texture is not None and not isinstance(settings.texture, str)):
        clear = np.array([mat.transparent for mat in mesh.materials], dtype=bool)
        if clear.any():
            fm = np.asarray(mesh.face_material)
            faces |= clear[fm] if len(fm) == m else bool(clear[0])
    floor = mesh.extras.get("floor")
    if floor:
        faces[:floor[0]] = False               # the floor (its faces first) stays opaque
        if out.vertex is not None:
            out.vertex = out.vertex.copy()
            out.vertex[mesh.n_vertices - floor[1]:] = 1.0
    out.faces = faces if faces.any() else None
    return out


def face_opacity(mesh, settings, kind: str) -> np.ndarray | None:
    """(m,) float32 opacity per face for the shadow maps' transparent casters (1: opaque), or None when
    every face is opaque: the outer side's opacity times the mean of its vertex opacities and its
    material's alpha (a cut-out material counts as opaque: its texture's alpha is per sample)."""
    alpha = opacity(mesh, settings, kind)
    if alpha.faces is None:
        return None
    out = np.where(alpha.faces, np.float32(alpha.front), np.float32(1.0)).astype(np.float32)
    if alpha.vertex is not None:
        out *= alpha.vertex[mesh.faces].mean(axis=1).astype(np.float32)
    if kind == "texture" and settings.color is None and mesh.materials and mesh.face_material is not None:
        rows = np.array([m.opacity_row()[0] if m.alpha_mode == "BLEND" else 1.0 for m in mesh.materials],
                        dtype=np.float32)
        fm = np.asarray(mesh.face_material)
        if len(fm) == len(out):
            out *= rows[fm]
    floor = mesh.extras.get("floor")
    if floor:
        out[:floor[0]] = 1.0
    out = np.where(alpha.faces, out, np.float32(1.0)).astype(np.float32)
    return out if (out < 1.0).any() else None


def partition(faces_mask: np.ndarray) -> tuple[np.ndarray, int]:
    """(order, n_opaque): the opaque faces first, then the transparent ones, each in input order
    (so that primitive ids, which break depth ties, follow the input order within each)."""
    order = np.concatenate([np.flatnonzero(~faces_mask), np.flatnonzero(faces_mask)]).astype(np.int64)
    return order, int(len(faces_mask) - faces_mask.sum())


def fragment_bytes(planes: int) -> int:
    """Bytes one listed fragment takes: FRAGMENT_BYTES and its varying planes."""
    return FRAGMENT_BYTES + 4 * planes


def tile_bytes(aa: int, threads: int) -> int:
    """The blended path's fixed per-thread buffers beyond the z-buffer's tile: the opaque layer's
    colour and coverage, the counts and the list offsets of a tile."""
    from .pipeline import TILE_H, TILE_W
    tw = aa * -(-TILE_W // aa)
    th = aa * -(-TILE_H // aa)
    return threads * tw * th * (16 + 4 + 8)


def fragment_limit(free_bytes: int, planes: int, threads: int) -> int:
    """The most fragments one tile's lists may hold when each of the threads may hold them
    at once in free_bytes."""
    return max(int(free_bytes) // (max(threads, 1) * fragment_bytes(planes)), 0)
