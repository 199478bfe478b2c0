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
  (0, 0) is the bottom-left corner of the texture image, v grows upwards;
* ``materials`` holds one :class:`surfcli.texture.Material` per material of
  the file's parts (OBJ + MTL: ``Kd`` with ``d`` as alpha and ``map_Kd``;
  glTF/GLB: ``baseColorFactor`` and ``baseColorTexture``; PLY: a
  ``TextureFile`` comment), and ``face_material`` the index of each face's;
  a file whose materials give no colour and no texture has ``materials=()``
  and ``face_material=None``, as a file without materials;
* ``extras["texture_warnings"]`` (only when there are any) lists, one line
  each, the textures the file names that could not be used (missing,
  unreadable, over the memory budget), whose parts are drawn with their
  material's colour; ``extras["up"]`` is the up axis used ("y" or "z"),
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


def load_mesh(path, up: str = "auto", crease: float | str | None = "auto", *,
              max_texture_bytes: int | None = None, textures: bool = True) -> Mesh:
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
    ``max_texture_bytes`` is the memory budget a texture may take with its
    pyramid (:func:`surfcli.texture.texture_bytes`; None: the default
    budget): a bigger one is refused from its header, before it is decoded,
    with a warning.  ``textures=False`` reads no texture images (the
    materials keep their colours).
    Raises :class:`MeshLoadError` for every problem with the file; a texture
    that cannot be used is not an error but a line in
    ``extras["texture_warnings"]``.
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
                parts, materials = [_Part(*_read_tri(p, name))], None
            else:
                parts, materials = _trimesh_parts(p, name, ext, extras, head, max_texture_bytes, textures)
            mesh_kwargs = _merge(parts, extras, materials)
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
            if mesh_kwargs["face_material"] is not None:
                mesh_kwargs["face_material"] = np.ascontiguousarray(mesh_kwargs["face_material"][~collapsed])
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
    if not extras.get("texture_warnings"):
        extras.pop("texture_warnings", None)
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

    def __init__(self, vertices, faces, normals=None, colors=None, uv=None, transform=None):
        self.vertices = vertices      # (n, 3) float64
        self.faces = faces            # (m, 3) int64, may hold bad indices
        self.normals = normals        # (n, 3) float64 or None, from the file
        self.colors = colors          # (n, 4) uint8 or None
        self.uv = uv                  # (n, 2) float or None
        self.transform = transform    # (4, 4) float64 or None
        self.back_colors = None       # (n, 4) uint8 or None: the inner side's (PLY back_red...)
        self.material = None          # its material's key for the file's _Materials, or None


_PLY_FACE_TEXCOORD = re.compile(rb"(?m)^property\s+list\s+\S+\s+\S+\s+texcoord\s*$")


def _trimesh_parts(p: Path, name: str, ext: str, extras: dict, head: bytes, max_texture_bytes, textures: bool):
    """(parts, their _Materials) of a file trimesh reads."""
    import trimesh

    options = {}
    ply_texture = None
    if ext == ".ply":
        header = head[:max(head.find(b"end_header"), 0)]
        if not _PLY_FACE_TEXCOORD.search(header):
            # texture coordinates per vertex (s t, u v): keep the file's vertices as they are, so
            # that per-vertex data that trimesh does not carry (colours beside uv) stays aligned
            options["fix_texture"] = False
        ply_texture = _ply_texture_file(header)
        options["skip_materials"] = True          # surfcli reads the TextureFile itself
    resolver = _asset_resolver(p, mtl_only=ext == ".obj")
    try:
        loaded = trimesh.load(str(p), file_type=ext[1:], process=False, resolver=resolver, **options)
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
        resolver = _asset_resolver(p, mtl_only=True)
        loaded = trimesh.load(io.BytesIO(data), file_type="obj", process=False, resolver=resolver)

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

    materials = _Materials(p, name, ext, extras, resolver, max_texture_bytes, textures, ply_texture)
    parts = []
    for geom, transform in items:
        if isinstance(geom, trimesh.Trimesh):
            if len(geom.faces):
                part = _part_from_trimesh(geom, transform, ext)
                part.material = materials.key_of(geom)
                parts.append(part)
        elif isinstance(geom, trimesh.PointCloud):
            extras["point_cloud"] = True
    return parts, materials


def _part_from_trimesh(geom, transform, ext: str) -> _Part:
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
    colors = uv = None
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
        if ext == ".ply":
            # trimesh keeps texture coordinates or vertex colours, not both: the colours from the file
            colors = _ply_colors(geom, n, ("red", "green", "blue", "alpha"))
    part = _Part(vertices, faces, normals, colors, uv, transform)
    if colors is not None and ext == ".ply":
        part.back_colors = _ply_colors(geom, n, ("back_red", "back_green", "back_blue"))
    return part


def _ply_texture_file(header: bytes) -> str | None:
    """The image a PLY header names in a ``comment TextureFile NAME`` line (MeshLab's), or None."""
    for raw in header.decode("utf-8", "replace").splitlines():
        index = raw.lower().find("texturefile")
        if raw.split()[:1] == ["comment"] and index >= 0:
            return raw[index + len("texturefile"):].strip() or None
    return None


def _ply_colors(geom, n: int, keys: tuple):
    """(n, 4) uint8 from a PLY file's integer vertex properties keys (red, green, blue[, alpha]),
    or None when the file has not all of the first three."""
    try:
        data = geom.metadata["_ply_raw"]["vertex"]["data"]      # a record array (binary) or a dict (ASCII)
        names = tuple(data.keys()) if isinstance(data, dict) else (data.dtype.names or ())
    except (AttributeError, KeyError, TypeError):
        return None
    if not all(k in names for k in keys[:3]):
        return None
    out = np.full((n, 4), 255, dtype=np.uint8)
    for ch, key in enumerate(keys):
        if key not in names:
            continue
        column = np.asarray(data[key])
        if column.size != n:
            return None
        column = column.reshape(n)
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


# --------------------------------------------------------------------------
# materials and textures

MAX_MTL_BYTES = 64 << 20       # a material library bigger than this is not read


def _file_problem(path: Path) -> str | None:
    """Why a file named by a mesh file cannot be read ("is missing"...), or None."""
    try:
        st = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return "is missing"
    except OSError as exc:
        return f"cannot be read ({exc.strerror or _one_line(exc)})"
    if stat.S_ISDIR(st.st_mode):
        return "is a folder"
    if not stat.S_ISREG(st.st_mode):
        return "is not a regular file"
    return None


def _asset_path(name: str, root: Path, folder: Path | None = None) -> tuple[Path | None, str | None]:
    """(path, problem) of a file that a mesh file names: where it lies and why it cannot be read, if so.

    Files are looked for under ``root`` (the mesh file's folder) only,
    first relative to ``folder`` (a material library's own folder, inside
    root), then to root, as trimesh does: the name as written, with
    backslashes read as slashes, percent-decoded (glTF URIs), without a
    leading slash, and its last component alone (a path from the exporter's
    machine).  A name that resolves outside root (``../x``, ``/etc/x``, a
    symbolic link out of it) is not read: when no candidate inside root
    exists but one outside does, the problem is "is outside the mesh file's
    folder", else "is missing".
    """
    from urllib.parse import unquote

    root = Path(os.path.abspath(root)).resolve()
    name = name.strip()
    forward = name.replace("\\", "/")
    names = []
    for n in (name, forward, unquote(forward), forward.lstrip("/"), unquote(forward).lstrip("/"),
              forward.rsplit("/", 1)[-1]):
        if n and n not in names:
            names.append(n)
    first, outside = None, False
    for base in ([folder] if folder is not None else []) + [root]:
        for n in names:
            try:
                c = (Path(base) / n).resolve()
            except (OSError, RuntimeError, ValueError):           # a symlink loop, a NUL byte
                continue
            if not c.is_relative_to(root):
                outside = outside or os.path.lexists(c)
                continue
            if os.path.lexists(c):
                return c, _file_problem(c)
            first = first or c
    if outside or first is None:
        return None, "is outside the mesh file's folder" if outside else "is missing"
    return first, "is missing"


def _asset_resolver(p: Path, mtl_only: bool):
    """A trimesh resolver for the files a mesh file names, inside its folder (see :func:`_asset_path`).

    It reads regular files only (never a FIFO or a device) and records what
    it was asked: ``served`` [(name, path, data)], ``failed`` {name: reason}.
    With mtl_only (OBJ) it serves the first request, the material library
    (up to MAX_MTL_BYTES), and refuses every later one, the textures, which
    surfcli reads itself.
    """
    import trimesh

    class _Assets(trimesh.resolvers.Resolver):
        def __init__(self):
            self.parent = str(Path(os.path.abspath(p)).parent)
            self.file_path, self.file_name = str(p), p.name
            self.served, self.failed, self.asked = [], {}, 0

        def get(self, key):
            key = str(key)
            self.asked += 1
            if mtl_only and self.asked > 1:
                raise FileNotFoundError(key)
            path, problem = _asset_path(key, Path(self.parent))
            if problem is None and mtl_only and os.path.getsize(path) > MAX_MTL_BYTES:
                problem = f"is over {MAX_MTL_BYTES >> 20} MiB, too large for a material library"
            if problem is not None:
                self.failed[key] = problem
                raise FileNotFoundError(f"{key} {problem}")
            data = path.read_bytes()
            self.served.append((key, path, data))
            return data

        def write(self, name, data):
            raise OSError("read-only")

        def namespaced(self, namespace):
            return self

        def keys(self):
            return iter(())

    return _Assets()


_MAP_OPTIONS = types.MappingProxyType({      # MTL texture options and how many arguments they take (at most)
    "-blendu": 1, "-blendv": 1, "-bm": 1, "-boost": 1, "-cc": 1, "-clamp": 1, "-imfchan": 1,
    "-mm": 2, "-o": 3, "-s": 3, "-t": 3, "-texres": 1, "-type": 1,
})


def _map_file_name(rest: str) -> str:
    """The file name of an MTL ``map_Kd`` statement's arguments: options such as ``-s 1 1 1`` left out,
    spaces inside the name kept."""
    rest = rest.strip()
    while rest.startswith("-"):
        head = rest.split(None, 1)
        option = head[0].lower()
        if option not in _MAP_OPTIONS:
            break
        rest = head[1] if len(head) > 1 else ""
        for k in range(_MAP_OPTIONS[option]):
            head = rest.split(None, 1)
            if not head or (k > 0 and option in ("-o", "-s", "-t") and not _is_number(head[0])):
                break
            rest = head[1] if len(head) > 1 else ""
    return rest.strip()


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _mtl_numbers(values: list[str]) -> list[float] | None:
    try:
        return [float(v) for v in values]
    except ValueError:
        return None


def _parse_mtl(text: str) -> dict:
    """{name: {"kd": [r, g, b] or None, "d": float or None, "map_kd": str or None}} of an MTL file
    (d: the dissolve, or 1 - Tr when only ``Tr`` is given and is below 1).

    Names are read as trimesh reads them (the words after ``newmtl`` joined
    by single spaces), so that they match the names of its materials; a
    later ``newmtl`` of the same name replaces an earlier one, as in trimesh.
    """
    materials = {}
    current = None
    for line in text.splitlines():
        words = line.strip().split()
        if len(words) <= 1:
            continue
        key = words[0].lower()
        if key == "newmtl":
            current = {"kd": None, "d": None, "map_kd": None}
            materials[" ".join(words[1:])] = current
        elif current is None:
            continue
        elif key == "kd":
            values = _mtl_numbers(words[1:4])
            if values:
                current["kd"] = values * 3 if len(values) == 1 else (values + [values[-1]] * 2)[:3]
        elif key == "d":
            values = _mtl_numbers(words[-1:])        # "d 0.5", "d -halo 0.5"
            if values:
                current["d"] = values[0]
                current["d_given"] = True
        elif key == "tr" and not current.get("d_given"):
            # "Tr 0.3": transparency, 1 - d (d wins when both are given).  Many exporters write
            # "Tr 1" for an opaque material (capsule.obj and fuze.obj among them), which the
            # letter of the format would make invisible: a Tr of 1 is read as opaque.
            values = _mtl_numbers(words[-1:])
            if values and values[0] < 1.0:
                current["d"] = 1.0 - values[0]
        elif key == "map_kd":
            start = line.lower().index("map_kd") + 6
            current["map_kd"] = _map_file_name(line[start:]) or None
    return materials


def _gltf_header(p: Path, ext: str) -> dict:
    """The JSON of a glTF file (the first chunk of a GLB), or {} if it cannot be read."""
    import json

    try:
        if ext == ".gltf":
            return json.loads(p.read_bytes())
        with open(p, "rb") as f:
            head = f.read(20)
            length, kind = struct.unpack_from("<I4s", head, 12)
            if kind != b"JSON" or length > os.path.getsize(p):
                return {}
            header = json.loads(f.read(length))
        return header if isinstance(header, dict) else {}
    except Exception:
        return {}


class _Materials:
    """The materials of one file: which one each part has (a key), and the surfcli
    :class:`~surfcli.texture.Material` made once for each, its texture read then."""

    def __init__(self, p: Path, name: str, ext: str, extras: dict, resolver, max_texture_bytes, textures: bool,
                 ply_texture: str | None = None):
        self.p, self.name, self.ext, self.extras = p, name, ext, extras
        self.resolver = resolver
        self.max_bytes, self.textures = max_texture_bytes, bool(textures)
        self.sources = {}                  # key -> the trimesh material
        self.mtl, self.mtl_folder = {}, None
        self._header = None
        self.ply_texture = ply_texture
        if ext == ".obj":
            if resolver.served:
                import trimesh

                mtl_name, mtl_path, data = resolver.served[0]
                self.mtl = _parse_mtl(trimesh.util.decode_text(data))
                self.mtl_folder = mtl_path.parent
            for mtl_name, problem in resolver.failed.items():
                if mtl_name.strip():
                    self.warn(f"material library {mtl_name.strip()} {problem}; drawing it without its materials")

    def warn(self, text: str) -> None:
        warnings_list = self.extras.setdefault("texture_warnings", [])
        line = f"{self.name}: {text}"
        if line not in warnings_list:
            warnings_list.append(line)

    def warn_texture(self, exc) -> None:
        self.warn(f"texture {exc.name} {exc.reason}; drawing the material's colour"
                  + (f" ({exc.hint})" if exc.hint else ""))

    def key_of(self, geom):
        """A hashable key for the material of a trimesh geometry, or None when it has none from the file."""
        import trimesh

        if self.ext == ".ply":
            return ("ply", self.ply_texture) if self.ply_texture else None
        material = getattr(geom.visual, "material", None)
        if material is None:
            return None
        if self.ext == ".obj":
            name = getattr(material, "name", None)
            return ("mtl", name) if isinstance(name, str) and name in self.mtl else None
        if not isinstance(material, trimesh.visual.material.PBRMaterial):
            return None
        key = ("pbr", id(material))
        self.sources[key] = material
        return key

    def resolve(self, parts: list) -> tuple[list, bool]:
        """([Material per part], whether any gives a colour or a texture)."""
        from ..texture import Material

        with_uv = {}
        for part in parts:
            if part.material is not None:
                with_uv[part.material] = with_uv.get(part.material, False) or part.uv is not None
        made, any_info = {}, False
        for key, has_uv in with_uv.items():
            made[key], info = self._make(key, has_uv)
            any_info |= info
        if self.ext in (".gltf", ".glb") and self.textures:
            # external images that could not be read and that no material above named by its name
            from urllib.parse import unquote

            for uri, problem in self.resolver.failed.items():
                label = unquote(uri.strip())
                if not any(f": texture {label} " in line for line in self.extras.get("texture_warnings", ())):
                    self.warn(f"texture {label} {problem}; drawing the material's colour")
        plain = Material("")
        return [plain if part.material is None else made[part.material] for part in parts], any_info

    def _load(self, label: str, has_uv: bool, load):
        """The Texture that load() returns, or None with a warning."""
        from ..texture import TextureError

        if not has_uv:
            self.warn(f"texture {label} is not used: the faces of its material have no texture coordinates")
            return None
        try:
            return load()
        except TextureError as exc:
            self.warn_texture(exc)
        except Exception as exc:        # Pillow failing to decode an image trimesh opened
            self.warn_texture(TextureError(label, f"cannot be read as an image ({_one_line(exc)})"))
        return None

    def _texture_file(self, file_name: str, has_uv: bool, folder):
        """The Texture of an image file the mesh file names (relative to folder, or to the mesh file's), or None."""
        from ..texture import load_image

        path, problem = _asset_path(file_name, self.p.parent, folder)
        if path is None:
            self.warn(f"texture {file_name} {problem}; drawing the material's colour")
            return None
        return self._load(file_name, has_uv, lambda: load_image(path, self.max_bytes, name=file_name))

    def _make(self, key, has_uv: bool):
        """(Material, whether it gives a colour or a texture) for a key."""
        from ..texture import Material, from_pil

        kind = key[0]
        if kind == "mtl":
            entry = self.mtl[key[1]]
            kd = entry["kd"] if entry["kd"] is not None else [1.0, 1.0, 1.0]
            d = entry["d"] if entry["d"] is not None else 1.0
            color = np.clip(np.nan_to_num(np.array(kd + [d], dtype=np.float64), nan=1.0), 0.0, 1.0)
            texture = None
            file_name = entry["map_kd"]
            if file_name is not None and self.textures:
                texture = self._texture_file(file_name, has_uv, self.mtl_folder)
            info = entry["kd"] is not None or entry["d"] is not None or file_name is not None
            return Material(key[1], color, texture, alpha_mode="BLEND" if color[3] < 1.0 else "OPAQUE"), info
        if kind == "ply":                           # a TextureFile comment: a white material with it
            texture = None
            if self.textures:
                texture = self._texture_file(key[1], has_uv, None)
            return Material("", (1.0, 1.0, 1.0, 1.0), texture), True
        material = self.sources[key]
        # glTF: baseColorFactor (trimesh keeps it as uint8) and baseColorTexture
        name = getattr(material, "name", None)
        factor = getattr(material, "baseColorFactor", None)
        color = (1.0, 1.0, 1.0, 1.0)
        if factor is not None:
            f = np.asarray(factor, dtype=np.float64).reshape(-1)
            f = f / 255.0 if np.issubdtype(np.asarray(factor).dtype, np.integer) else f
            if f.shape == (3,):
                f = np.append(f, 1.0)
            if f.shape == (4,):
                color = np.clip(np.nan_to_num(f, nan=1.0), 0.0, 1.0)
        image = getattr(material, "baseColorTexture", None)
        images = self._gltf_images(name)
        texture = None
        if self.textures:
            if image is not None:
                label, source = images[0][:2] if images else (f"of material {name!r}", "embedded")
                texture = self._load(label, has_uv, lambda: from_pil(image, label, self.max_bytes, source))
            else:
                for label, source, uri, ktx2 in images:
                    if ktx2:
                        problem = "is a KTX2 image, which surfcli cannot read"
                    else:
                        problem = self.resolver.failed.get(uri, "cannot be read as an image") if uri else \
                            "cannot be read as an image"
                    self.warn(f"texture {label} {problem}; drawing the material's colour")
        mode = str(getattr(material, "alphaMode", None) or "OPAQUE").upper()
        cutoff = getattr(material, "alphaCutoff", None)
        try:
            cutoff = 0.5 if cutoff is None else float(cutoff)
        except (TypeError, ValueError):
            cutoff = 0.5
        if mode not in ("OPAQUE", "BLEND", "MASK"):
            self.warn(f"material {name!r}: unknown alphaMode {mode!r}; drawing it opaque")
            mode = "OPAQUE"
        return (Material(name or "", color, texture, alpha_mode=mode, alpha_cutoff=cutoff, texture_alpha=True),
                factor is not None or image is not None or bool(images) or mode != "OPAQUE")

    def _gltf_images(self, material_name) -> list:
        """[(label, source, uri or None, is KTX2)] of the base colour images of the file's materials of this name."""
        if self._header is None:
            self._header = _gltf_header(self.p, self.ext)
        header = self._header
        out = []
        try:
            for mat in header.get("materials", []):
                if mat.get("name") != material_name:
                    continue
                ref = (mat.get("pbrMetallicRoughness") or {}).get("baseColorTexture")
                if not isinstance(ref, dict) or "index" not in ref:
                    continue
                texture = header["textures"][ref["index"]]
                index = texture.get("source")
                for ext_data in (texture.get("extensions") or {}).values():     # webp, basisu...
                    if isinstance(ext_data, dict) and "source" in ext_data:
                        index = ext_data["source"]
                image = header["images"][index]
                uri = image.get("uri")
                ktx2 = image.get("mimeType") == "image/ktx2" or (isinstance(uri, str) and uri.lower().endswith(".ktx2"))
                if isinstance(uri, str) and not uri.startswith("data:"):
                    from urllib.parse import unquote
                    where = _asset_path(uri, self.p.parent)[0]
                    entry = (unquote(uri), str(where) if where is not None else "embedded", uri, ktx2)
                else:
                    entry = (f"#{index} (embedded)", "embedded", None, ktx2)
                if entry not in out:
                    out.append(entry)
        except (KeyError, IndexError, TypeError, AttributeError):
            pass
        return out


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


def _merge(parts: list[_Part], extras: dict, materials: "_Materials | None" = None) -> dict:
    """Keyword arguments for Mesh (vertices, faces, normals, colors, uv, back_colors, materials,
    face_material) from all parts."""
    for part in parts:
        _clean_part(part, extras)
    parts = [part for part in parts if len(part.faces)]
    if not parts:
        return {"vertices": np.zeros((0, 3)), "faces": np.zeros((0, 3), np.int32),
                "normals": None, "colors": None, "uv": None, "back_colors": None,
                "materials": (), "face_material": None}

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

    # materials: one per distinct material of the parts, when any gives a colour or a texture
    unique, face_material = (), None
    if materials is not None:
        per_part, any_info = materials.resolve(parts)
        if any_info:
            index: dict = {}
            for material in per_part:
                index.setdefault(id(material), (len(index), material))
            unique = tuple(material for _, material in index.values())
            face_material = np.concatenate([np.full(len(part.faces), index[id(material)][0], dtype=np.int32)
                                            for part, material in zip(parts, per_part)])

    uv = None
    if all(part.uv is not None for part in parts):
        uv = np.concatenate([part.uv for part in parts]).astype(np.float32)
    elif any(part.uv is not None for part in parts) and any(m.texture is not None for m in unique):
        # parts without texture coordinates read (0, 0), as OpenGL's default attribute value
        uv = np.concatenate([np.zeros((len(part.vertices), 2)) if part.uv is None else part.uv
                             for part in parts]).astype(np.float32)

    return {"vertices": vertices, "faces": faces, "normals": normals, "colors": colors, "uv": uv,
            "back_colors": back_colors, "materials": unique, "face_material": face_material}
