"""Writing results to disk: images, depth maps, meshes and JSON, all atomically.

This module owns output paths and file writers.  :func:`check_output_path`
validates a destination before any rendering starts; every ``write_*``
function writes to a hidden temporary file in the destination's folder,
flushes and fsyncs it, then ``os.replace``-s it over the destination, so a
reader never sees a half-written file and a failed write leaves an existing
file untouched.  Every failure is an :class:`OutputError` whose one-line
message names the path.

Only numpy and the standard library are needed at import time; imageio is
imported inside :func:`write_image`.  Mesh formats are written here by hand
(no trimesh: this runs on the ``surfcli plot`` path).
"""

from __future__ import annotations

import json
import math
import os
import stat
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable

import numpy as np


class OutputError(ValueError):
    """A result that cannot be written; the message is one line naming the path."""


IMAGE_FORMATS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
MESH_FORMATS = (".ply", ".obj", ".stl", ".tri")
DEPTH_FORMATS = (".npy",)
JSON_FORMATS = (".json",)
MANIFEST_FORMATS = (".csv", ".json")                      # surfcli batch --manifest

#: The header comments surfcli writes into mesh files and honours when it reads them
#: (surfcli.sources.meshfile): the file is Z-up; its vertex colours are already lit.
MARK_UP = "surfcli up=z"
MARK_LIT = "surfcli colors=lit"

_JPEG_QUALITY = 95
ALPHA_FORMATS = (".png", ".tif", ".tiff", ".webp")        # the image formats that store alpha
_CHUNK_ROWS = 1 << 17      # rows formatted at a time for the text mesh formats


def _formats(kind: str) -> tuple[str, ...]:
    if kind == "image":
        return IMAGE_FORMATS
    if kind == "mesh":
        return MESH_FORMATS
    if kind == "depth":
        return DEPTH_FORMATS
    if kind == "json":
        return JSON_FORMATS
    if kind == "manifest":
        return MANIFEST_FORMATS
    raise ValueError(f"unknown output kind {kind!r} (image, mesh, depth, json or manifest)")


def check_output_path(path, kinds: tuple[str, ...] | str) -> Path:
    """Validate an output path before rendering and return it as a Path.

    ``kinds`` names the allowed kinds of file ("image", "mesh", "depth",
    "json"); the extension (case-insensitive) must belong to one of them.
    The parent folder must exist and be writable, and the path must not be a
    directory or another non-regular file.
    """
    if isinstance(kinds, str):
        kinds = (kinds,)
    allowed: list[str] = []
    for kind in kinds:
        allowed.extend(_formats(kind))
    name = str(path)
    if not name:
        raise OutputError("empty output path")
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in allowed:
        shown = f"'{p.suffix}'" if p.suffix else "no extension"
        raise OutputError(f"{name}: unsupported output type ({shown}); supported: {', '.join(allowed)}")
    try:
        st = os.stat(p)
    except (FileNotFoundError, NotADirectoryError):
        st = None
    except OSError as exc:
        raise OutputError(f"{name}: cannot use as output ({exc.strerror or exc})") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise OutputError(f"{name}: is a directory")
        if not stat.S_ISREG(st.st_mode):
            raise OutputError(f"{name}: exists and is not a regular file")
    parent = p.parent
    if not parent.exists():
        raise OutputError(f"{name}: folder '{parent}' does not exist")
    if not parent.is_dir():
        raise OutputError(f"{name}: '{parent}' is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{name}: folder '{parent}' is not writable")
    return p


# --------------------------------------------------------------------------
# the atomic write

def _new_file_mode(p: Path) -> int:
    """Permission bits for the result: the old file's, else 0o666 minus the umask."""
    try:
        return stat.S_IMODE(os.stat(p).st_mode)
    except OSError:
        pass
    mask = os.umask(0)      # there is no way to read the umask without setting it
    os.umask(mask)
    return 0o666 & ~mask


class Staged:
    """A set of writes that land together: ``with Staged() as stage: write_image(..., stage=stage)``.

    Each ``write_*`` given ``stage`` writes and fsyncs its temporary file but
    does not rename it; leaving the block renames every file into place, or,
    if the block raised (a failed render, encoder or disk, Ctrl-C), deletes
    every temporary file, so a run that fails changes none of its outputs.
    """

    def __init__(self):
        self._moves: list[tuple[str, Path]] = []

    def add(self, tmp: str, dest: Path) -> None:
        self._moves.append((tmp, dest))

    def commit(self) -> None:
        moves, self._moves = self._moves, []
        try:
            while moves:
                tmp, dest = moves[0]
                try:
                    os.replace(tmp, dest)
                except OSError as exc:
                    raise OutputError(f"{dest}: cannot write ({exc.strerror or exc})") from None
                moves.pop(0)
                _sync_folder(dest)
        finally:
            for tmp, _ in moves:
                _unlink(tmp)

    def abort(self) -> None:
        moves, self._moves = self._moves, []
        for tmp, _ in moves:
            _unlink(tmp)

    def __enter__(self) -> "Staged":
        return self

    def __exit__(self, kind, exc, tb) -> None:
        if kind is None:
            self.commit()
        else:
            self.abort()


def _unlink(path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _sync_folder(p: Path) -> None:
    """Make a rename in p's folder durable; not all systems allow fsync on a folder."""
    folder = p.parent if str(p.parent) else Path(".")
    try:
        dfd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def _atomic_write(p: Path, write: Callable[[BinaryIO], None], stage: Staged | None = None) -> None:
    """Run ``write(file)`` on a temp file next to ``p``, then move it into place.

    With ``stage``, the finished temp file is handed to it instead of renamed.
    """
    name = str(p)
    folder = p.parent if str(p.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{p.name}.", suffix=p.suffix)
    except OSError as exc:
        raise OutputError(f"{name}: cannot create a temporary file ({exc.strerror or exc})") from None
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _new_file_mode(p))
        if stage is not None:
            stage.add(tmp, p)
            return
        os.replace(tmp, p)
    except BaseException as exc:
        _unlink(tmp)
        if isinstance(exc, OutputError) or not isinstance(exc, Exception):
            raise
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        reason = " ".join(reason.split()) or type(exc).__name__
        raise OutputError(f"{name}: cannot write ({reason})") from exc
    _sync_folder(p)


# --------------------------------------------------------------------------
# images, depth, JSON

PNG_LEVEL = 1              # zlib level of PNG files: the fastest (Pillow's default is 6)


def check_png_level(level) -> int:
    """A PNG compression level, 0 (none) .. 9 (smallest); ValueError otherwise."""
    if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 0 <= int(level) <= 9:
        raise ValueError(f"the PNG compression level must be a whole number from 0 to 9, got {level!r}")
    return int(level)


def write_image(path, rgb: np.ndarray, stage: Staged | None = None, png_level: int | None = None) -> None:
    """Write (H, W, 3) uint8 RGB (or (H, W, 4) RGBA) to an image file.

    The format follows the extension: PNG, BMP, TIFF and WebP (written
    lossless) are exact; JPEG uses quality 95 with 4:4:4 chroma.  Alpha is
    accepted for PNG, TIFF and WebP only.  png_level: PNG's zlib level, 0..9
    (default :data:`PNG_LEVEL`, the fastest; 9 the smallest files, several times slower).
    """
    p = check_output_path(path, ("image",))
    ext = p.suffix.lower()
    arr = np.asarray(rgb)
    if arr.dtype != np.uint8:
        raise OutputError(f"{p}: image must be uint8, got {arr.dtype}")
    if arr.ndim != 3 or arr.shape[2] not in (3, 4) or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise OutputError(f"{p}: image must have shape (H, W, 3) or (H, W, 4), got {arr.shape}")
    if arr.shape[2] == 4 and ext not in ALPHA_FORMATS:
        raise OutputError(f"{p}: {ext} cannot store an alpha channel (use {', '.join(ALPHA_FORMATS)})")
    arr = np.ascontiguousarray(arr)
    options: dict = {}
    if ext in (".jpg", ".jpeg"):
        options["quality"] = _JPEG_QUALITY
        options["subsampling"] = 0          # 4:4:4: keep thin coloured lines sharp
    elif ext == ".png":
        options["compress_level"] = PNG_LEVEL if png_level is None else check_png_level(png_level)
    elif ext == ".webp":
        options["lossless"] = True
        options["exact"] = True             # keep RGB under fully transparent pixels

    _atomic_write(p, lambda f: _encode(f, arr, ext, options), stage)


def _encode(f, arr: np.ndarray, ext: str, options: dict) -> None:
    """Encode an image into the open file f: PNG by Pillow directly (the same bytes as imageio's
    Pillow plugin, without importing imageio's plugin machinery: about 40 ms of a process's first
    write), the other formats through imageio's Pillow plugin."""
    if ext == ".png":
        from PIL import Image
        Image.fromarray(arr).save(f, format="PNG", **options)
        return
    import imageio.v3 as iio
    iio.imwrite(f, arr, plugin="pillow", extension=ext, **options)


def write_depth(path, depth: np.ndarray, stage: Staged | None = None) -> None:
    """Write an (H, W) depth map as float32 to a .npy file."""
    p = check_output_path(path, ("depth",))
    arr = np.asarray(depth)
    if arr.ndim != 2 or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise OutputError(f"{p}: depth must be a real (H, W) array, got {arr.dtype} {arr.shape}")
    arr = np.ascontiguousarray(arr, dtype=np.float32)
    _atomic_write(p, lambda f: np.save(f, arr, allow_pickle=False), stage)


def _jsonable(obj):
    """Plain Python data for json: numpy values converted, non-finite floats -> None."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, str):
        return obj
    raise TypeError(f"cannot store a {type(obj).__name__} in JSON")


def write_json(path, obj, stage: Staged | None = None) -> None:
    """Write ``obj`` (dicts, lists, numbers, strings, numpy values) as indented UTF-8 JSON."""
    p = check_output_path(path, ("json",))
    try:
        text = json.dumps(_jsonable(obj), indent=2, ensure_ascii=False, allow_nan=False) + "\n"
    except (TypeError, ValueError, RecursionError) as exc:
        raise OutputError(f"{p}: cannot encode as JSON ({exc})") from None
    data = text.encode("utf-8")
    _atomic_write(p, lambda f: f.write(data), stage)


# --------------------------------------------------------------------------
# meshes

def write_mesh(path, vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray | None = None,
               stage: Staged | None = None, back_colors: np.ndarray | None = None, lit: bool = False,
               normals: np.ndarray | None = None, uv: np.ndarray | None = None) -> None:
    """Write a triangle mesh; the format follows the extension.

    vertices (n, 3) float64 world space; faces (m, 3) int, 0-based,
    counter-clockwise from the outer side; colors (n, 3) uint8 or None
    ((n, 4) is accepted, alpha is not written); back_colors (n, 3) uint8 or
    None, the inner side's (PLY only); lit: the colours are already lit;
    normals (n, 3) float or None, the vertex normals (PLY only); uv (n, 2)
    float or None, texture coordinates in the OBJ convention, v up (PLY only).

    * .ply: binary little-endian, double x y z, float nx ny nz when normals,
      uchar red green blue when colors, uchar back_red back_green back_blue
      when back_colors, float s t when uv
    * .obj: ``v x y z [r g b]`` (colours as 0..1 floats) and 1-based ``f`` lines
    * .stl: binary, float32, facet normal (P2-P1)x(P3-P1)/|...| (colours dropped)
    * .tri: the seed's text triangle list, 1-based (colours dropped)

    Every format records, in a header comment that surfcli's reader honours,
    that the world is Z-up (``surfcli up=z``) and, with lit, that the colours
    are lit (``surfcli colors=lit``), so reading the file back draws the same
    picture (:data:`MARK_UP`, :data:`MARK_LIT`).
    """
    p = check_output_path(path, ("mesh",))
    ext = p.suffix.lower()
    v = np.asarray(vertices)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or not np.issubdtype(v.dtype, np.number):
        raise OutputError(f"{p}: vertices must have shape (n, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise OutputError(f"{p}: faces must be integers of shape (m, 3), got {f.dtype} {f.shape}")
    v = np.ascontiguousarray(v, dtype=np.float64)
    f = np.ascontiguousarray(f, dtype=np.int64)
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise OutputError(f"{p}: faces refer to vertices outside 0..{len(v) - 1}")
    c = None
    if colors is not None:
        c = np.asarray(colors)
        if c.ndim != 2 or c.shape[0] != len(v) or c.shape[1] not in (3, 4):
            raise OutputError(f"{p}: colors must have shape (n, 3), got {c.shape}")
        if c.dtype != np.uint8:
            raise OutputError(f"{p}: colors must be uint8, got {c.dtype}")
        c = np.ascontiguousarray(c[:, :3])
    b = None
    if back_colors is not None:
        b = np.asarray(back_colors)
        if b.ndim != 2 or b.shape[0] != len(v) or b.shape[1] not in (3, 4) or b.dtype != np.uint8:
            raise OutputError(f"{p}: back colors must be uint8 of shape (n, 3), got {b.dtype} {b.shape}")
        b = np.ascontiguousarray(b[:, :3])
    nrm = _float_rows(p, "normals", normals, len(v), 3)
    st = _float_rows(p, "uv", uv, len(v), 2)
    if ext == ".stl" and len(f) >= 2 ** 32:
        raise OutputError(f"{p}: too many triangles for a binary STL file")
    marks = [MARK_UP] + ([MARK_LIT] if lit and c is not None else [])
    if ext == ".ply":
        _atomic_write(p, lambda out: _write_ply(out, v, f, c, b, marks, nrm, st), stage)
        return
    writer = {".obj": _write_obj, ".stl": _write_stl, ".tri": _write_tri}[ext]
    _atomic_write(p, lambda out: writer(out, v, f, c, marks), stage)



def _float_rows(p: Path, what: str, a, n: int, k: int) -> np.ndarray | None:
    """(n, k) float32 rows of a per-vertex attribute, or None; OutputError for another shape."""
    if a is None:
        return None
    arr = np.asarray(a)
    if arr.shape != (n, k) or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise OutputError(f"{p}: {what} must be numbers of shape ({n}, {k}), got {arr.dtype} {arr.shape}")
    return np.ascontiguousarray(arr, dtype=np.float32)


def _write_ply(out: BinaryIO, v: np.ndarray, f: np.ndarray, c: np.ndarray | None, b: np.ndarray | None,
               marks: list, nrm: np.ndarray | None = None, st: np.ndarray | None = None) -> None:
    header = ["ply", "format binary_little_endian 1.0", "comment written by surfcli",
              *(f"comment {mark}" for mark in marks),
              f"element vertex {len(v)}",
              "property double x", "property double y", "property double z"]
    fields = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")]
    if nrm is not None:
        header += ["property float nx", "property float ny", "property float nz"]
        fields += [("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")]
    if c is not None:
        header += ["property uchar red", "property uchar green", "property uchar blue"]
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    if b is not None:
        header += ["property uchar back_red", "property uchar back_green", "property uchar back_blue"]
        fields += [("back_red", "u1"), ("back_green", "u1"), ("back_blue", "u1")]
    if st is not None:
        header += ["property float s", "property float t"]
        fields += [("s", "<f4"), ("t", "<f4")]
    header += [f"element face {len(f)}", "property list uchar int vertex_indices", "end_header"]
    out.write(("\n".join(header) + "\n").encode("ascii"))

    vrec = np.empty(len(v), dtype=np.dtype(fields))
    vrec["x"], vrec["y"], vrec["z"] = v[:, 0], v[:, 1], v[:, 2]
    if c is not None:
        vrec["red"], vrec["green"], vrec["blue"] = c[:, 0], c[:, 1], c[:, 2]
    if b is not None:
        vrec["back_red"], vrec["back_green"], vrec["back_blue"] = b[:, 0], b[:, 1], b[:, 2]
    if nrm is not None:
        vrec["nx"], vrec["ny"], vrec["nz"] = nrm[:, 0], nrm[:, 1], nrm[:, 2]
    if st is not None:
        vrec["s"], vrec["t"] = st[:, 0], st[:, 1]
    out.write(vrec.tobytes())
    frec = np.empty(len(f), dtype=np.dtype([("n", "u1"), ("i", "<i4", (3,))]))
    frec["n"] = 3
    frec["i"] = f
    out.write(frec.tobytes())


def _write_obj(out: BinaryIO, v: np.ndarray, f: np.ndarray, c: np.ndarray | None, marks: list) -> None:
    out.write(f"# written by surfcli: {len(v)} vertices, {len(f)} triangles\n".encode("ascii"))
    out.write("".join(f"# {mark}\n" for mark in marks).encode("ascii"))
    if c is not None:
        out.write(b"# vertex colours: v x y z r g b with r g b in 0..1\n")
    for start in range(0, len(v), _CHUNK_ROWS):
        vv = v[start:start + _CHUNK_ROWS]
        if c is None:
            text = ("v %r %r %r\n" * len(vv)) % tuple(vv.ravel().tolist())
        else:
            cc = c[start:start + _CHUNK_ROWS] / 255.0
            rows = np.hstack([vv, cc]).ravel().tolist()
            text = ("v %r %r %r %.6g %.6g %.6g\n" * len(vv)) % tuple(rows)
        out.write(text.encode("ascii"))
    for start in range(0, len(f), _CHUNK_ROWS):
        ff = f[start:start + _CHUNK_ROWS] + 1
        out.write((("f %d %d %d\n" * len(ff)) % tuple(ff.ravel().tolist())).encode("ascii"))


def _write_stl(out: BinaryIO, v: np.ndarray, f: np.ndarray, c: np.ndarray | None, marks: list) -> None:
    tri = v[f]                                              # (m, 3, 3)
    with np.errstate(invalid="ignore", over="ignore"):
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        length = np.sqrt(np.einsum("ij,ij->i", cross, cross))
        ok = np.isfinite(length) & (length > 0)
        normal = np.zeros_like(cross)
        normal[ok] = cross[ok] / length[ok, None]
    rec = np.zeros(len(f), dtype=np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")]))
    rec["n"] = normal
    rec["v"] = tri
    # the header must not start with "solid", or readers take the file for ASCII
    out.write(f"binary STL written by surfcli; {MARK_UP}".encode("ascii").ljust(80, b" "))
    out.write(np.uint32(len(f)).astype("<u4").tobytes())
    out.write(rec.tobytes())


def _write_tri(out: BinaryIO, v: np.ndarray, f: np.ndarray, c: np.ndarray | None, marks: list) -> None:
    out.write(b"# surfcli triangle list; vertex and triangle numbers are 1-based\n"
              b"# vertex count, then rows 'i x y z'; triangle count, then rows 'i a b c'\n")
    out.write("".join(f"# {mark}\n" for mark in marks).encode("ascii"))
    out.write(f"{len(v)}\n".encode("ascii"))
    for start in range(0, len(v), _CHUNK_ROWS):
        vv = v[start:start + _CHUNK_ROWS]
        ids = np.arange(start + 1, start + 1 + len(vv), dtype=np.float64)
        rows = np.column_stack([ids, vv]).ravel().tolist()      # %d prints the float ids as integers
        out.write((("%d %r %r %r\n" * len(vv)) % tuple(rows)).encode("ascii"))
    out.write(f"{len(f)}\n".encode("ascii"))
    for start in range(0, len(f), _CHUNK_ROWS):
        ff = f[start:start + _CHUNK_ROWS] + 1
        ids = np.arange(start + 1, start + 1 + len(ff))
        table = np.column_stack([ids, ff])
        out.write((("%d %d %d %d\n" * len(ff)) % tuple(table.ravel().tolist())).encode("ascii"))
