"""Triangle mesh files on disk -> :class:`~surfcli.mesh.Mesh`.

This module owns reading mesh files: the checks made before a file is handed
to a parser (extension, existence, PLY/STL/GLB headers that announce more data
than the file holds), the conversion of whatever trimesh returns (a single
``Trimesh`` or a ``Scene`` whose nodes carry world transforms) into one
world-space, Z-up triangle list, the cleaning of bad faces, and the seed's
plain-text ``.tri`` triangle list.  It is the only module of surfcli that
imports trimesh, and it does so lazily inside functions so that ``surfcli plot``
never pays for it.

Conventions of the result:

* winding and face order are the file's; counter-clockwise is the outer side;
* ``normals`` are the file's vertex normals (renormalised); for a file
  without them, or with an explicit ``crease`` angle, smooth normals with
  sharp edges kept (see :func:`surfcli.mesh.crease_normals`), for which
  vertices on sharp edges are copied, or None with ``crease=None``;
* ``uv`` follows the OBJ/OpenGL convention trimesh uses for every format:
  (0, 0) is the bottom-left corner of the texture image, v grows upwards
  (texel row = (1 - v) * (h - 1));
* ``extras["texture"]`` is the texture image as (h, w, 3 or 4) uint8 when one
  was loaded; ``extras["up"]`` the up axis used ("y" or "z"),
  ``extras["dropped_faces"]`` how many faces were discarded as invalid.

Every failure is a :class:`MeshLoadError` with a one-line message that starts
with the file name.
"""

from __future__ import annotations

import io
import os
import re
import stat
import struct
import types
import warnings
from pathlib import Path

import numpy as np

from ..notices import warn
from ..mesh import DEFAULT_CREASE, Mesh, MeshError, averaged_vertex_normals, collapsed_faces, crease_normals, \
    drop_bad_faces, normalize_rows, weld_positions


class MeshLoadError(MeshError):
    """A mesh file that cannot be read; the message is one line naming the file."""


SUPPORTED = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf", ".tri")

_Y_UP = (".glb", ".gltf", ".obj", ".ply")
_TEXT_FORMATS = (".obj", ".off", ".gltf", ".tri")
_HEAD_BYTES = 1 << 16

# bytes of each PLY scalar type (read-only view: no module-level mutable state)
_PLY_SIZES = types.MappingProxyType({
    "char": 1, "uchar": 1, "int8": 1, "uint8": 1,
    "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
    "int": 4, "uint": 4, "int32": 4, "uint32": 4,
    "float": 4, "float32": 4, "double": 8, "float64": 8,
})



def default_up(path) -> str:
    """The up axis a file of this type usually has: "y" for glTF/GLB, OBJ and PLY (the
    Stanford scans and Blender exports), "z" for STL, OFF and .tri (CAD, 3D printing)."""
    return _default_up(Path(path).suffix.lower())


def _default_up(ext: str) -> str:
    return "y" if ext in _Y_UP else "z"


_NUMBER = rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_TRI_START = re.compile(rb"\s*\d+\s*\n\s*\d+\s+" + _NUMBER + rb"\s+" + _NUMBER + rb"\s+" + _NUMBER + rb"\s*\n")
_OBJ_LINE = re.compile(rb"^(?:v|vt|vn|f|o|g|s|mtllib|usemtl)\s", re.M)
_OFF_KEYWORD = re.compile(rb"(?:ST)?C?N?4?n?OFF\s")        # OFF and its variants: COFF, NOFF, 4OFF, STOFF...


def sniff_format(head: bytes, size: int) -> str | None:
    """The format a file's first bytes show (".ply", ".glb", ".gltf", ".off", ".stl", ".obj", ".tri"),
    or None when they show none clearly (the extension then decides).

    Magic numbers first (``ply``, ``glTF``, ``OFF``), then a binary STL's
    triangle count matching the file size exactly, an ASCII STL's ``solid``
    ... ``facet``, a glTF JSON object with an ``asset``, OBJ statements, and
    the seed's .tri counts.
    """
    if head.startswith((b"ply\n", b"ply\r\n")):
        return ".ply"
    if head.startswith(b"glTF"):
        return ".glb"
    if len(head) >= 84 and 84 + 50 * struct.unpack_from("<I", head, 80)[0] == size:
        return ".stl"
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if b"\0" in head:
        return None
    if _OFF_KEYWORD.match(text):
        return ".off"
    if text[:5].lower() == b"solid" and b"facet" in text.lower():
        return ".stl"
    if text.startswith(b"{") and b'"asset"' in text:
        return ".gltf"
    if _TRI_START.match(re.sub(rb"(?m)#.*$", b"", head)):
        return ".tri"
    if _OBJ_LINE.search(head) and re.search(rb"(?m)^v\s", head):
        return ".obj"
    return None


_MARK = re.compile(rb"\bsurfcli\s+(up|colors)=([a-z]+)")


def surfcli_marks(head: bytes, ext: str) -> dict:
    """What a file surfcli wrote says of itself in its header comments (surfcli.output.MARK_UP,
    MARK_LIT): {"up": "z", "colors": "lit"}, or only what is there ({} for other files).

    Read from PLY header comments, OBJ and .tri comment lines before the data
    and the 80-byte header of a binary STL, so that text further in the file
    cannot pose as a mark.
    """
    if ext == ".ply":
        end = head.find(b"end_header")
        lines = [line for line in head[:max(end, 0)].splitlines() if line.startswith(b"comment ")]
    elif ext in (".obj", ".tri"):
        lines = []
        for line in head.splitlines():
            stripped = line.strip()
            if stripped and not stripped.startswith(b"#"):
                break
            lines.append(stripped)
    elif ext == ".stl" and not head.lstrip().lower().startswith(b"solid"):
        lines = [head[:80]]
    else:
        return {}
    marks = {}
    for line in lines:
        for key, value in _MARK.findall(line):
            key, value = key.decode(), value.decode()
            if (key, value) in (("up", "y"), ("up", "z"), ("colors", "lit")):
                marks[key] = value
    return marks


def load_mesh(path, up: str = "auto", crease: float | str | None = "auto") -> Mesh:
    """Read a mesh file into a world-space, Z-up :class:`Mesh`.

    ``up`` is the file's up axis: "auto" (what a file surfcli wrote says of
    itself, else :func:`default_up`), "y" (the file is rotated
    (x, y, z) -> (x, -z, y)) or "z" (kept as is).
    ``crease``: "auto" keeps the file's vertex normals and gives a file
    without them smooth normals made by :func:`surfcli.mesh.crease_normals`
    at the default angle (corners welded by position, edges sharper than
    that kept sharp; vertices on them are copied); a number of degrees makes
    such normals from the geometry whether or not the file has normals
    (replacing the file's); None keeps the file's vertices and normals as
    they are and leaves a file without normals to the renderer's plain
    per-vertex average.
    Raises :class:`MeshLoadError` for every problem with the file.
    """
    name = str(path)
    p = Path(path)
    ext = p.suffix.lower()
    up_key = str(up).lower()
    if up_key not in ("auto", "y", "z"):
        raise MeshLoadError(f"{name}: unknown up axis {up!r} (use auto, y or z)")
    replace_normals = crease is not None and not (isinstance(crease, str) and crease == "auto")
    if replace_normals:
        if isinstance(crease, (bool, np.bool_)) or not isinstance(crease, (int, float, np.integer, np.floating)) \
                or not 0.0 <= float(crease) <= 180.0:
            raise MeshLoadError(f"{name}: crease must be 'auto', None or an angle of 0..180 degrees, "
                                f"got {crease!r}")
        crease = float(crease)
    elif crease is not None:
        crease = DEFAULT_CREASE

    size, head = _open_checks(p, name)
    actual = sniff_format(head, size)
    if actual is not None and actual != ext:
        shown = "a .tri triangle list" if actual == ".tri" else _format_name(actual)
        if ext in SUPPORTED:
            warn(f"{name} looks like {shown}, not {_format_name(ext)}; reading it as {shown}")
        else:
            warn(f"{name} has no mesh file extension but looks like {shown}; reading it as {shown}")
        ext = actual
    if ext not in SUPPORTED:
        shown = f"'{p.suffix}'" if p.suffix else "no extension"
        raise MeshLoadError(
            f"{name}: unsupported mesh file type ({shown}, and its contents are no format surfcli knows); "
            f"supported: {', '.join(SUPPORTED)}")
    _precheck(p, name, ext, size, head)
    marks = surfcli_marks(head, ext)
    if up_key == "auto":
        up_key = marks.get("up") or _default_up(ext)

    extras: dict = {}
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            if ext == ".tri":
                parts = [_Part(*_read_tri(p, name))]
            else:
                parts = _trimesh_parts(p, ext, extras)
            mesh_kwargs = _merge(parts, extras)
    except MeshLoadError:
        raise
    except Exception as exc:  # trimesh / numpy / PIL failures of any kind
        raise MeshLoadError(f"{name}: cannot read {_format_name(ext)} file ({_one_line(exc)})") from None

    if len(mesh_kwargs["faces"]) == 0:
        why = "no triangles to draw"
        if extras.get("dropped_faces"):
            reasons = extras.pop("drop_reasons", {})
            detail = ", ".join(f"{count} {reason}" for reason, count in reasons.items() if count)
            why += f" (all {extras['dropped_faces']} faces were invalid" + (f": {detail})" if detail else ")")
        elif extras.get("point_cloud"):
            why += " (the file is a point cloud)"
        else:
            why += f" (no faces found: empty or not a valid {_format_name(ext)} file)"
        raise MeshLoadError(f"{name}: {why}")

    if up_key == "y":
        mesh_kwargs["vertices"] = _y_up_to_z_up(mesh_kwargs["vertices"])
        if mesh_kwargs["normals"] is not None:
            mesh_kwargs["normals"] = _y_up_to_z_up(mesh_kwargs["normals"])
    if replace_normals and mesh_kwargs["normals"] is not None:
        mesh_kwargs["normals"] = None             # an explicit crease angle: normals from the geometry
        extras["file_normals_replaced"] = True
    if crease is not None and mesh_kwargs["normals"] is None:
        plain = mesh_kwargs["colors"] is None and mesh_kwargs["uv"] is None and mesh_kwargs["back_colors"] is None
        position = weld_positions(mesh_kwargs["vertices"])
        collapsed = collapsed_faces(mesh_kwargs["faces"], position)
        if collapsed.any() and not collapsed.all():     # slivers of float noise: no area once welded
            mesh_kwargs["faces"] = np.ascontiguousarray(mesh_kwargs["faces"][~collapsed])
            extras["dropped_faces"] = extras.get("dropped_faces", 0) + int(collapsed.sum())
        source, mesh_kwargs["faces"], mesh_kwargs["normals"] = crease_normals(
            mesh_kwargs["vertices"], mesh_kwargs["faces"], crease, weld=plain, position=position)
        for attr in ("vertices", "colors", "uv", "back_colors"):
            if mesh_kwargs[attr] is not None:
                mesh_kwargs[attr] = mesh_kwargs[attr][source]
        extras["crease"] = float(crease)
    extras["up"] = up_key
    if marks.get("colors") == "lit" and mesh_kwargs["colors"] is not None:
        extras["lit"] = True                  # a Gouraud render's colours: draw them as they are
    extras.pop("point_cloud", None)
    extras.pop("drop_reasons", None)
    return Mesh(name=p.name, extras=extras, **mesh_kwargs)


def _y_up_to_z_up(a: np.ndarray) -> np.ndarray:
    """(n, 3) rows turned (x, y, z) -> (x, -z, y): a rotation (det +1), same dtype."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 0]
    out[:, 1] = -a[:, 2]
    out[:, 2] = a[:, 1]
    return out


# --------------------------------------------------------------------------
# checks before parsing

def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    if len(text) > 200:
        text = text[:197] + "..."
    return text


def _format_name(ext: str) -> str:
    return {".glb": "GLB", ".gltf": "glTF", ".tri": "triangle list"}.get(ext, ext[1:].upper())


def _open_checks(p: Path, name: str) -> tuple[int, bytes]:
    """Size and first bytes of the file; MeshLoadError if it cannot be read."""
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise MeshLoadError(f"{name}: no such file") from None
    except PermissionError:
        raise MeshLoadError(f"{name}: permission denied") from None
    except OSError as exc:
        raise MeshLoadError(f"{name}: cannot access file ({exc.strerror or _one_line(exc)})") from None
    if stat.S_ISDIR(st.st_mode):
        raise MeshLoadError(f"{name}: is a directory, not a mesh file")
    if not stat.S_ISREG(st.st_mode):
        raise MeshLoadError(f"{name}: not a regular file")
    if st.st_size == 0:
        raise MeshLoadError(f"{name}: empty file")
    try:
        with open(p, "rb") as f:
            head = f.read(_HEAD_BYTES)
    except PermissionError:
        raise MeshLoadError(f"{name}: permission denied") from None
    except OSError as exc:
        raise MeshLoadError(f"{name}: cannot read file ({exc.strerror or _one_line(exc)})") from None
    return st.st_size, head


def _precheck(p: Path, name: str, ext: str, size: int, head: bytes) -> None:
    """Cheap header checks that catch broken files before a parser allocates memory."""
    if ext in _TEXT_FORMATS and b"\0" in head:
        raise MeshLoadError(f"{name}: binary data in a text format ({_format_name(ext)}) file")
    if ext == ".ply":
        _check_ply(p, name, size, head)
    elif ext == ".stl":
        _check_stl(name, size, head)
    elif ext == ".glb":
        if head[:4] != b"glTF" or len(head) < 12:
            raise MeshLoadError(f"{name}: not a binary glTF file (no 'glTF' magic)")
        total = struct.unpack_from("<I", head, 8)[0]
        if size < total:
            raise MeshLoadError(
                f"{name}: truncated GLB file (header announces {total} bytes, file has {size})")
    elif ext == ".gltf":
        if not head.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"{"):
            raise MeshLoadError(f"{name}: not a glTF JSON file")


def _check_ply(p: Path, name: str, size: int, head: bytes) -> None:
    if not (head.startswith(b"ply\n") or head.startswith(b"ply\r\n")):
        raise MeshLoadError(f"{name}: not a PLY file (missing 'ply' magic line)")
    end = head.find(b"end_header")
    if end < 0:
        raise MeshLoadError(f"{name}: PLY header has no end_header line (truncated or not PLY)")
    nl = head.find(b"\n", end)
    if nl < 0:
        if len(head) < size:
            raise MeshLoadError(f"{name}: PLY header is too long")
        data_start = size
    else:
        data_start = nl + 1
    try:
        lines = head[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise MeshLoadError(f"{name}: PLY header is not ASCII text") from None

    fmt = None
    elements: list[list] = []   # [name, count, min bytes (binary), tokens]
    for lineno, line in enumerate(lines, 1):
        tok = line.split()
        if not tok or tok[0] in ("ply", "comment", "obj_info"):
            continue
        bad = MeshLoadError(f"{name}: bad PLY header line {lineno}: {line.strip()[:60]!r}")
        if tok[0] == "format":
            if len(tok) < 2 or tok[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise bad
            fmt = tok[1]
        elif tok[0] == "element":
            if len(tok) != 3:
                raise bad
            try:
                count = int(tok[2])
            except ValueError:
                raise bad from None
            if count < 0:
                raise bad
            elements.append([tok[1], count, 0])
        elif tok[0] == "property":
            if not elements:
                raise bad
            if len(tok) >= 5 and tok[1] == "list":
                if tok[2] not in _PLY_SIZES or tok[3] not in _PLY_SIZES:
                    raise bad
                elements[-1][2] += _PLY_SIZES[tok[2]]      # an empty list still has its count
            elif len(tok) == 3 and tok[1] in _PLY_SIZES:
                elements[-1][2] += _PLY_SIZES[tok[1]]
            else:
                raise bad
        else:
            raise bad
    if fmt is None:
        raise MeshLoadError(f"{name}: PLY header has no format line")

    announced = " and ".join(f"{count} '{el}'" for el, count, _ in elements) + " elements"
    if fmt == "ascii":
        need = sum(count for _, count, _ in elements)
        have = _count_lines(p, data_start, size, need)
        if have < need:
            raise MeshLoadError(
                f"{name}: truncated PLY file (header announces {announced}: {need} lines, "
                f"but only {have} data lines follow)")
    else:
        need = sum(count * nbytes for _, count, nbytes in elements)
        have = size - data_start
        if have < need:
            raise MeshLoadError(
                f"{name}: truncated PLY file (header announces {announced}, which need at "
                f"least {need} bytes, but the file has {have} bytes of data)")


def _count_lines(p: Path, start: int, size: int, enough: int) -> int:
    """Number of text lines from byte ``start`` to the end (stops counting at ``enough``)."""
    count = 0
    last = b"\n"
    with open(p, "rb") as f:
        f.seek(start)
        while count < enough:
            chunk = f.read(1 << 22)
            if not chunk:
                break
            count += chunk.count(b"\n")
            last = chunk[-1:]
    if last != b"\n" and count < enough:
        count += 1
    return count


def _check_stl(name: str, size: int, head: bytes) -> None:
    count = struct.unpack_from("<I", head, 80)[0] if len(head) >= 84 else None
    binary_size = None if count is None else 84 + 50 * count
    # binary headers often start with "solid" too; ASCII STL has no NUL bytes
    looks_ascii = head.lstrip().lower().startswith(b"solid") and b"\0" not in head
    if looks_ascii and binary_size != size:
        return      # ASCII STL: trimesh parses it (and we check the result)
    if count is None:
        raise MeshLoadError(f"{name}: too short for a binary STL file ({size} bytes)")
    if size < binary_size:
        raise MeshLoadError(
            f"{name}: truncated or invalid binary STL (header announces {count} triangles = "
            f"{binary_size} bytes, file has {size})")


# --------------------------------------------------------------------------
# the seed's .tri triangle list

def _read_tri(p: Path, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) float64, faces (m, 3) int64, 0-based) from a .tri file.

    Layout: a vertex count N, N rows ``i x y z``, a triangle count E, E rows
    ``i a b c`` whose a b c are vertex numbers ``i``.  Numbering starts at 0
    or 1 (decided by the first vertex row) and must be consecutive.  Blank
    lines and ``#`` comments are ignored.  Faces naming missing vertices are
    left for the cleaning step to drop.
    """
    try:
        text = p.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError:
        raise MeshLoadError(f"{name}: not a text file") from None
    except OSError as exc:
        raise MeshLoadError(f"{name}: cannot read file ({exc.strerror or _one_line(exc)})") from None
    lines = text.splitlines()
    if "#" in text:
        lines = [line.split("#", 1)[0] for line in lines]
    contents = [line.strip() for line in lines]
    linenos = [i for i, c in enumerate(contents, 1) if c]     # 1-based numbers of content lines
    contents = [c for c in contents if c]
    last_line = len(lines)
    pos = 0

    def count(what: str) -> int:
        nonlocal pos
        if pos >= len(contents):
            raise MeshLoadError(f"{name}: line {last_line}: file ends before the {what} count")
        lineno, content = linenos[pos], contents[pos]
        pos += 1
        try:
            value = int(content)
        except ValueError:
            raise MeshLoadError(
                f"{name}: line {lineno}: expected the {what} count, got {content[:40]!r}") from None
        if value < 0:
            raise MeshLoadError(f"{name}: line {lineno}: negative {what} count {value}")
        return value

    def table(n: int, what: str, integer: bool) -> np.ndarray:
        nonlocal pos
        rows = contents[pos:pos + n]
        if len(rows) < n:
            raise MeshLoadError(
                f"{name}: line {last_line}: file ends after {len(rows)} of {n} {what} rows")
        first = pos
        pos += n
        values = _bulk_numbers(rows, 4 * n, integer)
        if values is not None:
            return values.reshape(n, 4)
        parsed = []                                 # slow path, row by row: names the bad line
        for k, content in enumerate(rows):
            tok = content.split()
            if len(tok) != 4:
                raise MeshLoadError(f"{name}: line {linenos[first + k]}: expected 4 numbers "
                                    f"in a {what} row, got {len(tok)}")
            try:
                parsed.append([float(int(t)) for t in tok] if integer else [float(t) for t in tok])
            except (ValueError, OverflowError):
                raise MeshLoadError(f"{name}: line {linenos[first + k]}: bad number in "
                                    f"{what} row {content[:60]!r}") from None
        return np.array(parsed, dtype=np.float64).reshape(n, 4)

    n = count("vertex")
    first_vertex = pos
    vrows = table(n, "vertex", integer=False)
    m = count("triangle")
    frows = table(m, "triangle", integer=True)
    if pos < len(contents):
        raise MeshLoadError(f"{name}: line {linenos[pos]}: unexpected content after the last triangle")

    base = 0
    if n:
        ids = vrows[:, 0]
        base = ids[0]
        if base not in (0.0, 1.0):
            raise MeshLoadError(f"{name}: line {linenos[first_vertex]}: vertex numbering must "
                                f"start at 0 or 1, got {ids[0]:g}")
        wrong = np.flatnonzero(ids != base + np.arange(n))
        if len(wrong):
            k = int(wrong[0])
            raise MeshLoadError(f"{name}: line {linenos[first_vertex + k]}: vertex number "
                                f"{ids[k]:g} out of sequence (expected {base + k:g})")
    vertices = np.ascontiguousarray(vrows[:, 1:])
    # huge numbers become -1 (out of range, dropped later) instead of overflowing
    idx = frows[:, 1:]
    faces = np.where(np.abs(idx) < 2 ** 62, idx, -1.0).astype(np.int64) - int(base)
    return vertices, faces


def _bulk_numbers(rows: list[str], expected: int, integer: bool) -> np.ndarray | None:
    """All numbers of ``rows`` as float64 (integers checked), or None if any is bad."""
    if not rows:
        return np.zeros(0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # numpy warns when it stops at a bad token
        try:
            values = np.fromstring(" ".join(rows), dtype=np.float64, sep=" ")
        except (ValueError, DeprecationWarning):
            return None
    if values.size != expected:
        return None
    if integer and not (np.isfinite(values).all() and (values == np.rint(values)).all()):
        return None
    return values


# --------------------------------------------------------------------------
# trimesh

class _Part:
    """One triangle set in world space (before merging)."""

    def __init__(self, vertices, faces, normals=None, colors=None, uv=None,
                 texture=None, transform=None):
        self.vertices = vertices      # (n, 3) float64
        self.faces = faces            # (m, 3) int64, may hold bad indices
        self.normals = normals        # (n, 3) float64 or None, from the file
        self.colors = colors          # (n, 4) uint8 or None
        self.uv = uv                  # (n, 2) float or None
        self.texture = texture        # PIL image or None
        self.transform = transform    # (4, 4) float64 or None
        self.back_colors = None       # (n, 4) uint8 or None: the inner side's (PLY back_red...)


def _trimesh_parts(p: Path, ext: str, extras: dict) -> list[_Part]:
    import trimesh

    try:
        loaded = trimesh.load(str(p), file_type=ext[1:], process=False)
    except IndexError:
        if ext != ".obj":
            raise
        # trimesh's OBJ reader fails on faces that name missing vertices:
        # drop those faces and read the rest
        data, dropped = _obj_without_bad_faces(p.read_bytes())
        if not dropped:
            raise
        extras["dropped_faces"] = extras.get("dropped_faces", 0) + dropped
        reasons = extras.setdefault("drop_reasons", {})
        key = "with vertex indices out of range"
        reasons[key] = reasons.get(key, 0) + dropped
        loaded = trimesh.load(io.BytesIO(data), file_type="obj", process=False,
                              resolver=trimesh.resolvers.FilePathResolver(str(p)))

    items = []                                    # (geometry, transform or None)
    if isinstance(loaded, trimesh.Scene):
        graph = loaded.graph
        for node in graph.nodes_geometry:
            transform, geom_name = graph[node]
            geom = loaded.geometry.get(geom_name)
            if geom is not None:
                items.append((geom, np.asarray(transform, dtype=np.float64)))
    else:
        items.append((loaded, None))

    parts = []
    for geom, transform in items:
        if isinstance(geom, trimesh.Trimesh):
            if len(geom.faces):
                parts.append(_part_from_trimesh(geom, transform))
        elif isinstance(geom, trimesh.PointCloud):
            extras["point_cloud"] = True
    return parts


def _part_from_trimesh(geom, transform) -> _Part:
    # Whether the FILE had vertex normals: trimesh's loaders put them in the
    # cache; asking `.vertex_normals` first would compute and cache them.
    try:
        has_normals = "vertex_normals" in geom._cache
    except Exception:
        has_normals = False
    vertices = np.asarray(geom.vertices, dtype=np.float64)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"vertices are not 3-D points (array of shape {vertices.shape})")
    faces = np.asarray(geom.faces, dtype=np.int64).reshape(-1, 3)
    n = len(vertices)
    normals = None
    if has_normals:
        normals = np.asarray(geom.vertex_normals, dtype=np.float64)
        if normals.shape != (n, 3):
            normals = None
    colors = uv = texture = None
    visual = geom.visual
    kind = getattr(visual, "kind", None)
    if kind == "vertex":
        c = np.asarray(visual.vertex_colors)
        if c.shape == (n, 4):
            colors = c.astype(np.uint8)
    elif kind == "face":
        c = np.asarray(visual.face_colors)
        if c.shape == (len(faces), 4):
            colors = _face_to_vertex_colors(n, faces, c)
    elif kind == "texture":
        u = getattr(visual, "uv", None)
        if u is not None and np.shape(u) == (n, 2):
            uv = np.asarray(u, dtype=np.float64)
            texture = _material_image(getattr(visual, "material", None))
    part = _Part(vertices, faces, normals, colors, uv, texture, transform)
    if colors is not None and kind == "vertex":
        part.back_colors = _ply_back_colors(geom, n)
    return part


def _ply_back_colors(geom, n: int):
    """(n, 4) uint8 from a PLY file's back_red, back_green, back_blue vertex properties, or None."""
    try:
        data = geom.metadata["_ply_raw"]["vertex"]["data"]
        names = data.dtype.names or ()
    except (AttributeError, KeyError, TypeError):
        return None
    keys = ("back_red", "back_green", "back_blue")
    if not all(k in names for k in keys) or len(data) != n:
        return None
    out = np.full((n, 4), 255, dtype=np.uint8)
    for ch, key in enumerate(keys):
        column = np.asarray(data[key]).reshape(n)
        if not np.issubdtype(column.dtype, np.integer):
            return None
        out[:, ch] = np.clip(column, 0, 255)
    return out


def _face_to_vertex_colors(n: int, faces: np.ndarray, face_colors: np.ndarray) -> np.ndarray:
    """(n, 4) uint8: mean colour of the faces around each vertex (faces must be in range)."""
    ok = ((faces >= 0) & (faces < n)).all(axis=1)
    f = faces[ok]
    fc = face_colors[ok].astype(np.float64)
    flat = f.ravel()
    counts = np.bincount(flat, minlength=n)
    out = np.full((n, 4), 255.0)
    used = counts > 0
    for ch in range(4):
        s = np.bincount(flat, weights=np.repeat(fc[:, ch], 3), minlength=n)
        out[used, ch] = s[used] / counts[used]
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def _material_image(material):
    """The base colour image of a trimesh material, or None (also for trimesh's placeholder)."""
    if material is None:
        return None
    image = getattr(material, "baseColorTexture", None)
    if image is None:
        image = getattr(material, "image", None)
    if image is None or not hasattr(image, "size") or not hasattr(image, "mode"):
        return None
    try:
        if tuple(image.size) == (2, 2):
            # trimesh gives UV-only meshes a 2x2 single-colour placeholder
            px = np.asarray(image)
            if px.size and (px.reshape(4, -1) == px.reshape(4, -1)[0]).all():
                return None
    except Exception:
        return None
    return image


def _texture_array(image) -> np.ndarray:
    """(h, w, 3 or 4) uint8 from a PIL image."""
    mode = image.mode
    if mode not in ("RGB", "RGBA"):
        alpha = "A" in mode or "transparency" in getattr(image, "info", {})
        image = image.convert("RGBA" if alpha else "RGB")
    return np.ascontiguousarray(np.asarray(image, dtype=np.uint8))


def _obj_without_bad_faces(data: bytes) -> tuple[bytes, int]:
    """OBJ text without the `f` lines whose indices name missing v/vt/vn entries."""
    lines = data.split(b"\n")
    limits = [0, 0, 0]
    for line in lines:
        tok = line.split(None, 1)
        if tok:
            key = tok[0]
            if key == b"v":
                limits[0] += 1
            elif key == b"vt":
                limits[1] += 1
            elif key == b"vn":
                limits[2] += 1
    kept = []
    dropped = 0
    for line in lines:
        tok = line.split()
        if tok and tok[0] == b"f" and not _obj_face_ok(tok[1:], limits):
            dropped += 1
            continue
        kept.append(line)
    return b"\n".join(kept), dropped


def _obj_face_ok(corners: list[bytes], limits: list[int]) -> bool:
    for corner in corners:
        for k, field in enumerate(corner.split(b"/")[:3]):
            if not field:
                continue
            try:
                i = int(field)
            except ValueError:
                return False
            if i == 0 or i > limits[k] or i < -limits[k]:
                return False
    return True


# --------------------------------------------------------------------------
# cleaning and merging

def _clean_part(part: _Part, extras: dict) -> None:
    """Apply the transform, drop invalid faces and unused vertices (in place)."""
    v = part.vertices
    n = len(v)
    f = part.faces.reshape(-1, 3)
    total = len(f)
    f = f[((f >= 0) & (f < n)).all(axis=1)]

    if part.transform is not None and not np.array_equal(part.transform, np.eye(4)):
        t = part.transform
        lin = t[:3, :3]
        v = v @ lin.T + t[:3, 3]
        det = np.linalg.det(lin)
        if part.normals is not None:
            if np.isfinite(det) and abs(det) > 1e-300:
                part.normals = part.normals @ np.linalg.inv(lin)   # rows times inv-transpose
            else:
                part.normals = None
        if det < 0:
            f = f[:, ::-1]      # a mirror flips the winding; restore counter-clockwise
    part.transform = None

    in_range = f
    f = drop_bad_faces(v, f.astype(np.int32, copy=False))
    extras["dropped_faces"] = extras.get("dropped_faces", 0) + (total - len(f))
    if len(f) == 0 and total:
        reasons = extras.setdefault("drop_reasons", {})
        for reason, count in _drop_reasons(v, in_range, total - len(in_range)).items():
            reasons[reason] = reasons.get(reason, 0) + count

    used = np.zeros(n, dtype=bool)
    used[f.ravel()] = True
    if not used.all():
        remap = np.cumsum(used) - 1
        f = remap[f].astype(np.int32)
        v = v[used]
        for attr in ("normals", "colors", "uv", "back_colors"):
            a = getattr(part, attr)
            if a is not None:
                setattr(part, attr, a[used])
    part.vertices = np.ascontiguousarray(v, dtype=np.float64)
    part.faces = np.ascontiguousarray(f, dtype=np.int32)

    if part.normals is not None:
        nrm = np.asarray(part.normals, dtype=np.float64)
        nrm = np.where(np.isfinite(nrm), nrm, 0.0)
        nrm = normalize_rows(nrm)
        bad = ~(nrm.any(axis=1))
        if bad.any():
            fill = _averaged(part.vertices, part.faces)
            nrm[bad] = fill[bad]
        part.normals = nrm


def _drop_reasons(v: np.ndarray, f: np.ndarray, out_of_range: int) -> dict:
    """Why faces were dropped, for the error message when none is left: {reason: count}.

    f holds the faces whose indices are in range (all of them invalid).
    The classes follow the renderer's test: finite corners, three distinct
    indices, and a cross product (P2 - P1) x (P3 - P1) that is finite and
    not zero in double precision.
    """
    reasons = {"with vertex indices out of range": out_of_range}
    if len(f) == 0:
        return reasons
    corners = v[f]                                          # (m, 3, 3)
    finite = np.isfinite(corners).all(axis=(1, 2))
    distinct = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    with np.errstate(all="ignore"):
        cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    ok = finite & distinct
    big = ok & ~np.isfinite(cross).all(axis=1)
    reasons["with a NaN or infinite corner"] = int((~finite).sum())
    reasons["with a repeated corner"] = int((finite & ~distinct).sum())
    reasons["of zero area (in double precision)"] = int((ok & ~big).sum())
    if big.any():
        extent = float(np.abs(corners[big]).max())
        reasons[f"too large for double precision (coordinates up to {extent:.3g})"] = int(big.sum())
    return reasons


def _averaged(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(n, 3) float64 unit vertex normals, the renderer's area-weighted average."""
    return averaged_vertex_normals(vertices, faces).astype(np.float64)


def _merge(parts: list[_Part], extras: dict) -> dict:
    """Keyword arguments for Mesh (vertices, faces, normals, colors, uv) from all parts."""
    for part in parts:
        _clean_part(part, extras)
    parts = [part for part in parts if len(part.faces)]
    if not parts:
        return {"vertices": np.zeros((0, 3)), "faces": np.zeros((0, 3), np.int32),
                "normals": None, "colors": None, "uv": None, "back_colors": None}

    offsets = np.cumsum([0] + [len(part.vertices) for part in parts[:-1]])
    vertices = np.concatenate([part.vertices for part in parts])
    faces = np.concatenate([part.faces + np.int32(off) for part, off in zip(parts, offsets)])

    normals = None
    if any(part.normals is not None for part in parts):
        chunks = []
        for part in parts:
            if part.normals is None:
                chunks.append(_averaged(part.vertices, part.faces))
            else:
                chunks.append(part.normals)
        normals = np.concatenate(chunks).astype(np.float32)

    colors = back_colors = None
    if all(part.colors is not None for part in parts):
        colors = np.concatenate([part.colors for part in parts])
        if all(part.back_colors is not None for part in parts):
            back_colors = np.concatenate([part.back_colors for part in parts])

    uv = None
    if all(part.uv is not None for part in parts):
        uv = np.concatenate([part.uv for part in parts]).astype(np.float32)
        images = {id(part.texture): part.texture for part in parts if part.texture is not None}
        if len(images) == 1 and all(part.texture is not None for part in parts):
            image = next(iter(images.values()))
            try:
                extras["texture"] = _texture_array(image)
            except Exception as exc:       # a broken image must not block the geometry
                extras["texture_error"] = _one_line(exc)
        elif len(images) > 1:
            extras["texture_error"] = "several textures in one file are not supported"

    return {"vertices": vertices, "faces": faces, "normals": normals, "colors": colors, "uv": uv,
            "back_colors": back_colors}
