"""Resolve kernels: per-sample colour from the raster buffers, box-filtered to pixels.

The rasterizer leaves, per sample, the primitive id (2 * face + back, -1 for
none) and the interpolated varyings.  :func:`_resolve` turns those into an
8-bit RGB image, averaging each aa x aa block of samples (supersampling).
"""

from __future__ import annotations

import numpy as np

from . import kernel
from .modes import MODE_FACE, MODE_VARYINGS, MODE_CONSTANT  # noqa: F401



@kernel
def _resolve(prim, vbuf, face_f, face_b, const_f, const_b, mode, bg, aa, out, oy, ox, ny, nx, sy0, sx0):
    """Write out[oy:oy+ny, ox:ox+nx] ((H, W, 3) uint8), averaging aa x aa samples.

    Output pixel (oy + j, ox + i) is the mean of samples (sy0 + j aa + dj,
    sx0 + i aa + di), 0 <= dj, di < aa, of prim (Hs, Ws) i4 and vbuf
    (K, Hs, Ws) f4 varying planes (K >= 3 for MODE_VARYINGS); face_f, face_b
    (F, 3) f4; const_f, const_b (1, 3) f4 (one row: the colour of each
    side); bg (3,) f4.
    """
    inv = 1.0 / (aa * aa)
    for jo in range(ny):
        j = oy + jo
        for io in range(nx):
            i = ox + io
            r = 0.0
            g = 0.0
            b = 0.0
            for sj in range(sy0 + jo * aa, sy0 + jo * aa + aa):
                for si in range(sx0 + io * aa, sx0 + io * aa + aa):
                    # (kept inline, here and in lines._resolve_lines: as a shared
                    # helper returning a tuple it runs many times slower in the
                    # ahead-of-time build)
                    p = prim[sj, si]
                    if p < 0:
                        c0 = bg[0]
                        c1 = bg[1]
                        c2 = bg[2]
                    elif mode == MODE_VARYINGS:
                        c0 = vbuf[0, sj, si]
                        c1 = vbuf[1, sj, si]
                        c2 = vbuf[2, sj, si]
                    else:
                        if mode == MODE_FACE:
                            src = face_b if (p & 1) == 1 else face_f
                            f = p >> 1
                        else:
                            src = const_b if (p & 1) == 1 else const_f
                            f = 0
                        c0 = src[f, 0]
                        c1 = src[f, 1]
                        c2 = src[f, 2]
                    r += c0
                    g += c1
                    b += c2
            out[j, i, 0] = _to_byte(r * inv)
            out[j, i, 1] = _to_byte(g * inv)
            out[j, i, 2] = _to_byte(b * inv)


@kernel
def _to_byte(v):
    """[0, 1] -> 0..255, rounded, clamped (branch-free)."""
    return np.uint8(min(max(v * 255.0 + 0.5, 0.0), 255.0))
