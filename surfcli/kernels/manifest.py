"""The manifest of kernels: every kernel the wrappers call, where it lives, and its one signature.

The registry (:mod:`surfcli.kernels.registry`) takes the kernels' names and
modules from here, the ahead-of-time build (:mod:`surfcli.kernels.aot`)
compiles exactly these signatures, and the warm-up
(:mod:`surfcli.kernels.warm`) loads or compiles each of them.  Adding a
kernel is one row here.

The types are the exact Numba types the wrappers pass (C-contiguous arrays,
int64/float64/boolean scalars); tests/test_aot.py checks the table against
what the wrappers really pass, and prints the rows to paste when they differ.
Kernels listed in :data:`JIT_ONLY` are not compiled ahead of time (none
today: every kernel runs as fast ahead of time as under the JIT).
"""

from __future__ import annotations

# Numba type expressions for the arguments the wrappers pass.
I8 = "int64"
F8 = "float64"
B1 = "boolean"
I64V = "int64[::1]"
I64M = "int64[:, ::1]"
I32V = "int32[::1]"
F64V = "float64[::1]"
F32V = "float32[::1]"
U8V = "uint8[::1]"
I32M = "int32[:, ::1]"
F64M = "float64[:, ::1]"
F32M = "float32[:, ::1]"
F32C = "float32[:, :, ::1]"
U8C = "uint8[:, :, ::1]"
U8M = "uint8[:, ::1]"

#: the arguments that carry a shading program (see surfcli.kernels.program)
PROGRAM = (("prog", I64V), ("uni", F64V), ("lights", F64M), ("face_f", F32M), ("face_b", F32M),
           ("cmap", F32M), ("texels", U8M), ("levels", I64M), ("mat", F32M), ("mat_lv", I64M),
           ("face_mat", I32V), ("shadow_maps", F32V), ("shadow_index", I64V), ("shadow_info", F64M))

#: kernel name -> (source module, return type, ((parameter, type), ...))
KERNELS: dict[str, tuple[str, str, tuple[tuple[str, str], ...]]] = {
    "_project": ("raster", "void", (
        ("pos", F64M), ("m", F64M), ("width", I8), ("height", I8), ("gx", F8), ("gy", F8),
        ("sv", F64M), ("code", U8V), ("lo", I8), ("hi", I8))),
    "_setup": ("raster", "UniTuple(int64, 3)", (
        ("faces", I32M), ("code", U8V), ("sv", F64M), ("width", I8), ("height", I8), ("cull", I8),
        ("tri", I32M), ("state", U8V), ("tile_w", I8), ("tile_h", I8), ("n_tx", I8), ("counts", I64V),
        ("lo", I8), ("hi", I8))),
    "_clip": ("raster", "UniTuple(int64, 2)", (
        ("faces", I32M), ("state", U8V), ("pos", F64M), ("m", F64M), ("var_f", F32M), ("var_b", F32M),
        ("gx", F8), ("gy", F8), ("n_base", I8),
        ("out_clip", F64M), ("out_var_f", F32M), ("out_var_b", F32M),
        ("sub_faces", I32M), ("sub_face_id", I32V), ("sub_start", I64V))),
    "_setup_sub": ("raster", "UniTuple(int64, 2)", (
        ("sub_faces", I32M), ("sub_face_id", I32V), ("sv", F64M),
        ("width", I8), ("height", I8), ("cull", I8), ("tri", I32M), ("offset", I8))),
    "_bin": ("raster", "void", (
        ("state", U8V), ("sub_start", I64V), ("n_faces", I8), ("tri", I32M),
        ("tile_w", I8), ("tile_h", I8), ("n_tx", I8), ("counts", I64V), ("cursor", I64V),
        ("bins", I32V), ("fill", B1), ("lo", I8), ("hi", I8))),
    "_raster_lines": ("lines", "int64", (
        ("pos", F64M), ("m", F64M), ("seg", I32M), ("cue", F64V), ("code", I32V), ("hw", F64V), ("W", I8),
        ("H", I8), ("depth", F32M), ("lbuf", F32M), ("depth_test", B1))),
    "_setup_lines": ("lines", "void", (
        ("pos", F64M), ("m", F64M), ("seg", I32M), ("cue", F64V), ("code", I32V), ("hw", F64V), ("W", I8),
        ("H", I8), ("out", F64M), ("lo", I8), ("hi", I8))),
    "_bin_lines": ("lines", "void", (
        ("L", F64M), ("lo", I8), ("hi", I8), ("W", I8), ("H", I8), ("tile_w", I8), ("tile_h", I8), ("n_tx", I8),
        ("counts", I64V), ("cursor", I64V), ("bins", I32V), ("fill", B1))),
    "_vertex_normals": ("geometry", "void", (
        ("vertices", F64M), ("faces", I32M), ("out", F32M))),
    "_valid_faces": ("geometry", "int64", (
        ("vertices", F64M), ("faces", I32M), ("keep", U8V))),
    "_grid_faces": ("geometry", "void", (
        ("rows", I8), ("cols", I8), ("flip", B1), ("out", I32M))),
    "_used_mask": ("geometry", "void", (
        ("faces", I32M), ("used", U8V))),
    "_bounds": ("geometry", "int64", (
        ("points", F64M), ("used", U8V), ("out", F64V))),
    "_view_extents": ("geometry", "void", (
        ("points", F64M), ("used", U8V), ("view", F64M), ("ortho", B1), ("out", F64V))),
    "_weld_positions": ("geometry", "void", (
        ("bits", I64M), ("salt", I8), ("table", I64V), ("position", I64V))),
    "_crease_fans": ("geometry", "int64", (
        ("vertices", F64M), ("faces", I32M), ("corner_pos", I64V), ("cos_crease", F8),
        ("e1", I64V), ("e2", I64V), ("weld", B1), ("start", I64V), ("members", I64V), ("parent", I64V),
        ("fan_sum", F64M), ("corner_out", I64V), ("source", I64V))),
    "_shade": ("lighting", "void", (
        ("points", F64M), ("normals", F32M), ("lights", F64M), ("base_f", F32M), ("base_b", F32M),
        ("out_f", F32M), ("out_b", F32M), ("lo", I8), ("hi", I8), ("ks", F8), ("shininess", F8),
        ("eye", F64V), ("ortho", B1), ("split", B1))),
    "_fill_tiles": ("fill", "int64", (
        ("tiles", I32V), ("cursor", I64V), ("tile_w", I8), ("tile_h", I8), ("n_tx", I8), ("W", I8), ("H", I8),
        ("tile_start", I64V), ("bins", I32V), ("tri", I32M), ("sv", F64M), ("var_f", F32M), ("var_b", F32M),
        ("nd", I8), ("kx", I8), ("depth", F32M), ("prim", I32M), ("vbuf", F32C), ("cnt", I32M), ("op", I8),
        ("do_count", B1), ("scratch", F64M), ("mrow", F32V), ("wrow", F64V))),
    "_draw_tiles": ("fill", "int64", (
        ("tiles", I32V), ("cursor", I64V), ("tile_w", I8), ("tile_h", I8), ("n_tx", I8), ("W", I8), ("H", I8),
        ("tile_start", I64V), ("bins", I32V), ("tri", I32M), ("sv", F64M), ("var_f", F32M), ("var_b", F32M),
        ("nd", I8), ("depth", F32M), ("prim", I32M), ("vbuf", F32C), ("op", I8),
        ("scratch", F64M), ("mrow", F32V), ("wrow", F64V), ("lines", F64M), ("line_start", I64V),
        ("line_bins", I32V), ("lbuf", F32M), ("lcol", F32M), *PROGRAM, ("bgimg", F32C),
        ("aa", I8), ("out", U8C))),
    "_blend_tiles": ("blend", "int64", (
        ("tiles", I32V), ("cursor", I64V), ("tile_w", I8), ("tile_h", I8), ("n_tx", I8), ("W", I8), ("H", I8),
        ("tile_start", I64V), ("n_opaque", I8), ("bins", I32V), ("tri", I32M), ("sv", F64M), ("var_f", F32M),
        ("var_b", F32M), ("nd", I8), ("depth", F32M), ("prim", I32M), ("vbuf", F32C), ("lbuf", F32M),
        ("lcol", F32M), ("cnt", I32M), ("frame", B1), ("scratch", F64M), ("mrow", F32V), ("wrow", F64V), *PROGRAM,
        ("bgimg", F32C), ("aa", I8), ("out", U8C), ("limit", I8), ("stats", I64V))),
    "_layer_count": ("shadow", "void", (
        ("pts", F64M), ("faces", I32M), ("valid", U8V), ("nu", I8), ("nv", I8), ("persp", B1),
        ("start", I64V), ("cursor", I64V), ("data", F32V), ("alpha", F32V), ("fill", B1))),
    "_layer_sort": ("shadow", "void", (("start", I64V), ("data", F32V))),
    "_shadow_vertices": ("shadow", "void", (
        ("points", F64M), ("normals", F32M), ("lights", F64M), ("cast", I64V), ("mw", F64M), ("bias", F64M),
        ("lit_f", F32M), ("lit_b", F32M), ("prelit_f", B1), ("prelit_b", B1), ("out_f", F32M), ("out_b", F32M),
        ("lo", I8), ("hi", I8))),
    "_shade_resolve": ("shade", "void", (
        ("prim", I32M), ("vbuf", F32C), ("lbuf", F32M), ("lcol", F32M), *PROGRAM, ("bgimg", F32C), ("lines", B1),
        ("aa", I8), ("out", U8C), ("oy", I8), ("ox", I8), ("ny", I8), ("nx", I8), ("sy0", I8), ("sx0", I8))),
}

#: kernels the ahead-of-time build leaves to the JIT (see the module docstring)
JIT_ONLY: frozenset = frozenset()


def modules() -> dict[str, tuple[str, ...]]:
    """source module -> the kernels taken from it, in table order."""
    out: dict[str, list[str]] = {}
    for name, (module, _, _) in KERNELS.items():
        out.setdefault(module, []).append(name)
    return {m: tuple(names) for m, names in out.items()}


def signature(name: str) -> str:
    """The Numba signature string of kernel `name`, e.g. ``"void(float64[:, ::1], ...)"``."""
    _, ret, params = KERNELS[name]
    return f"{ret}({', '.join(t for _, t in params)})"
