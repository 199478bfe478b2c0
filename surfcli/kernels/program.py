"""The shading program and the fragment operations: plain constants shared by kernels and callers.

A *program* tells the shade stage how to colour a sample (see
:mod:`surfcli.kernels.shade`).  It is data, not code, so that the kernels
stay monomorphic (cacheable and compiled ahead of time): an int64 array
``prog`` of codes and varying-plane offsets (indices ``P_*``) and a float64
array ``uni`` of uniforms (indices ``U_*``), next to the uniform arrays (the
lights, per-face tables, the colour table, the texture pyramid and the
materials).  :mod:`surfcli.pipeline` builds programs; this module only names
their fields, so that callers need not import a kernel module (and with it
Numba) to do so.
"""

# ---- fragment operations of the fill (what a covered sample does)
OP_DEPTH = 0        # depth test, write depth only (a depth pass)
OP_DRAW = 1         # depth test, write depth, primitive id and varyings (the z-buffer)
OP_ALWAYS = 2       # no test, write everything (drawing order decides: the painter)
OP_TEST = 3         # depth test, write primitive id and varyings, keep the depth (for blending)
OP_COUNT = 4        # depth test, write nothing, count the passing fragments per sample (an A-buffer's sizes)
OP_LIST = 5         # depth test, append each passing fragment (depth, id, varyings) to its sample's list
OP_OVER = 6         # depth test, add the fragment under what earlier ones let through (nearest-first layers)

# ---- prog fields
P_SHADE = 0         # how light is applied: SHADE_*
P_BASE = 1          # where the base colour c0 comes from: BASE_*
P_COLOR = 2         # varying plane of an RGB colour (vertex colours, or Gouraud's lit colours)
P_NORMAL = 3        # varying planes of the eye-space normal (3), Phong
P_POS = 4           # varying planes of the eye-space position (3), Phong
P_LIGHT = 5         # varying planes of Gouraud's clamped D (3) and S (3; absent when U_KS is 0)
P_VALUE = 6         # varying plane of the colour-map value
P_UV = 7            # varying planes of the texture coordinates (2)
P_DUV = 8           # planes of their derivatives per sample step: ds/dx, ds/dy, dt/dx, dt/dy
P_FILTER = 9        # FILTER_*
P_WRAP = 10         # WRAP_*
P_ORTHO = 11        # 1: the eye vector is (0, 0, 1)
P_LINES = 12        # 1: the whole-frame line buffer holds line samples (drawn on top), for the blend of
                    # surfcli.kernels.blend (the shade stage's _shade_resolve takes its own flag)
P_FACE = 13         # 1: face tables are indexed by face (else one row per side)
P_ALPHA = 14        # varying plane of a per-vertex opacity (PLY RGBA colours), -1 for none
P_BLEND = 15        # how fragment lists are composited: BLEND_DEPTH (exact) or BLEND_ORDER (drawing order)
P_TEXALPHA = 16     # 1: the texels' alpha multiplies the opacity (textured programs)
P_SHADOWS = 17      # shadow-casting lights (rows of shadow_info; 0: no shadows)
P_SHADOW_TERMS = 18  # Gouraud: varying plane of the first shadowed light's own terms (3 per light: its
                    # lit colour C_l, or D_l; 6: D_l, S_l; 1 with P_SHADOW_RATIO); flat: the face tables' column
P_EXTRA = 19        # varying planes after the derivative planes (see surfcli.kernels.fill._fill_tile)
P_FLOOR = 20        # the first this many drawn faces are the floor (base colour U_FLOOR with a colour map)
P_SHADOW_COS = 21   # Gouraud: varying plane of the first shadowed light's bias, signed as the cosine
                    # <n, e> (one per light, see surfcli.shadows.vertex_bias); flat: the face tables'
                    # column of them; -1: from the normal planes P_NORMAL (Phong)
P_SHADOW_RATIO = 22  # 1: each light's term is one plane, its share D_l / D of the finished colour (grey
                    # lights, no specular), so that the colour becomes C (1 - sum (1 - v_l) D_l / D)
P_SHADOW_MAPPED = 23  # 1: Gouraud's planes P_POS hold, per shadowed light, the sample's map position and
                    # its depth less the bias (u, v, d - b), interpolated from the vertices (orthographic
                    # maps without transparent casters or softness), instead of the eye position
PROG_SIZE = 24

SHADE_NONE = 0      # c0 as it is
SHADE_VERTEX = 1    # Gouraud: colours (or D and S) interpolated from the vertices
SHADE_FACE = 2      # flat: one lit colour (or D and S) per face and side
SHADE_PIXEL = 3     # Phong: the model per sample from the interpolated normal

BASE_LIT = 0        # the sample's colour is finished: Gouraud's interpolated colour (P_COLOR) or
                    # the face table's colour (flat), or the constant side colour (SHADE_NONE)
BASE_CONST = 1      # c0 = the side's colour (uni U_FRONT / U_BACK)
BASE_VERTEX = 2     # c0 = the interpolated vertex colour (P_COLOR)
BASE_MAP = 3        # c0 = the colour table's entry for the value (P_VALUE)
BASE_TEXTURE = 4    # c0 = the face's material colour times its texture at (s, t) (P_UV)

FILTER_NEAREST = 0
FILTER_BILINEAR = 1
FILTER_TRILINEAR = 2
FILTERS = {"nearest": FILTER_NEAREST, "bilinear": FILTER_BILINEAR, "trilinear": FILTER_TRILINEAR}
WRAP_REPEAT = 0
WRAP_CLAMP = 1
WRAPS = {"repeat": WRAP_REPEAT, "clamp": WRAP_CLAMP}

BLEND_DEPTH = 0     # nearest first by (depth, primitive id): the exact, order-independent result
BLEND_ORDER = 1     # in the lists' order (drawing order), each over the last: the painter's blending
BLEND_LISTS = 2     # as BLEND_DEPTH, always through the lists (no layered tiles: for tests and comparisons)

# ---- uni fields
U_KS = 0            # specular reflectance KS (0: none)
U_SHININESS = 1     # Blinn-Phong exponent P
U_CLIM = 2          # colour-map value range lo, hi (2)
U_NAN = 4           # colour of faces whose value is undefined (3)
U_FRONT = 7         # the outer side's constant colour (3)
U_BACK = 10         # the inner side's (3)
U_BG = 13           # the background (3)
U_LINE = 16         # the line colour (3)
U_ALPHA_FRONT = 19  # the outer side's opacity (1: opaque)
U_ALPHA_BACK = 20   # the inner side's
U_BG_ALPHA = 21     # the background's opacity: 1, or 0 for --background none
U_FLOOR = 22        # the floor's colour (3), with P_FLOOR
UNI_SIZE = 25

# ---- the columns of a set-up line segment (one row of surfcli.kernels.lines._setup_lines's output)
L_XA = 0            # end a: sample x, y, NDC z
L_YA = 1
L_ZA = 2
L_XB = 3            # end b
L_YB = 4
L_ZB = 5
L_IWA = 6           # 1/w of each end
L_IWB = 7
L_QA = 8            # cue/w of each end
L_QB = 9
L_HW = 10           # half the width, in samples
L_CODE = 11         # 2k, k the colour code (a row of the line colour table)
L_OK = 12           # 1: drawn; 0: nothing to draw (behind the eye, beyond the far plane, off the grid)
LC = 13

# ---- shadow_info columns: one row per shadow-casting light (see surfcli.shadows)
S_LIGHT = 0         # the light's row in the light table (its index in the lighting loop)
S_KIND = 1          # SMAP_ORTHO or SMAP_CUBE
S_NU = 2            # map width, height in texels (a cube map: each face N x N)
S_NV = 3
S_OFFSET = 4        # the depth map's first element in shadow_maps (a cube: its six faces in turn), stored
                    # in 4 x 4 blocks (see surfcli.kernels.shadow._block); the lists are row-major
S_LISTS = 5         # the transparent casters' list starts in shadow_index (-1: none)
S_LIST_DATA = 6     # their (depth, transmission) pairs' first element in shadow_maps
S_TEXEL = 7         # an ortho map's texel in world units; a cube face's texel at distance 1 (2 / (N - 2))
S_BIAS = 8          # the bias: S_BIAS + S_SLOPE tan(angle to the light) texels, plus S_EPS world units
S_SLOPE = 9
S_SOFT = 10         # tan of the light's angular radius (--shadow-softness; 0: hard shadows)
S_EPS = 11
S_M = 12            # ortho: eye -> map rows (u texels, v texels, depth) 3 x 4; cube: the light's eye position
S_DIR = 24          # the unit direction toward the light, eye space (ortho)
S_UNIT = 27         # world units per unit of the map's depth (ortho: half the depth range; cube: 1)
S_COLS = 28
SMAP_ORTHO = 0
SMAP_CUBE = 1

#: a cube map's faces (eye-space axes): per face its axis F, right R and up U (map u along R, v down U)
CUBE_FACES = (
    ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    ((-1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
    ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0)),
    ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ((0.0, 0.0, 1.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    ((0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
)
