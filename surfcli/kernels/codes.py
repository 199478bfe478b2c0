"""Outcodes and triangle states of the raster kernels (shared with their callers).

A module of plain constants, so that callers need not import a kernel module
(and with it Numba) to name them.
"""

# outcode bits
OUT_NEAR = 1
OUT_FAR = 2
OUT_LEFT = 4
OUT_RIGHT = 8
OUT_BOTTOM = 16
OUT_TOP = 32
OUT_BAD = 64                            # non-finite coordinates
OUT_W = 128                             # w < W_MIN: cannot be projected (e.g. the eye itself)
W_MIN = 1e-100

# triangle-state values written by _setup
TRI_EMPTY = 0
TRI_DRAW = 1
TRI_CLIP = 2
