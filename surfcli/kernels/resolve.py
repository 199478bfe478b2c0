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
    (F, 3) f4; const_f, const_b, bg (3,) f4.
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
                    p = prim[sj, si]
                    if p < 0:
                        r += bg[0]
                        g += bg[1]
                        b += bg[2]
                    elif mode == MODE_VARYINGS:
                        r += vbuf[0, sj, si]
                        g += vbuf[1, sj, si]
                        b += vbuf[2, sj, si]
                    elif mode == MODE_FACE:
                        f = p >> 1
                        if (p & 1) == 1:
                            r += face_b[f, 0]
                            g += face_b[f, 1]
                            b += face_b[f, 2]
                        else:
                            r += face_f[f, 0]
                            g += face_f[f, 1]
                            b += face_f[f, 2]
                    else:
                        if (p & 1) == 1:
                            r += const_b[0]
                            g += const_b[1]
                            b += const_b[2]
                        else:
                            r += const_f[0]
                            g += const_f[1]
                            b += const_f[2]
            out[j, i, 0] = _to_byte(r * inv)
            out[j, i, 1] = _to_byte(g * inv)
            out[j, i, 2] = _to_byte(b * inv)


@kernel
def _to_byte(v):
    v = v * 255.0 + 0.5
    if v < 0.0:
        return np.uint8(0)
    if v > 255.0:
        return np.uint8(255)
    return np.uint8(int(v))
