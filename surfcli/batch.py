"""Rendering many mesh files at once: ``surfcli batch`` and ``surfcli.batch(...)``.

The steps, all of them done before the first render starts except the last:

1. :func:`collect` turns the inputs (files, folders, ``--recursive`` folder
   trees, glob patterns) into one list of files, in input order, each file
   once.  A folder contributes its files with a mesh extension
   (:data:`MESH_SUFFIXES`), by name; a symlinked folder seen before is not
   entered again, so a symlink loop ends.
2. :func:`plan` names every output from the ``--name`` template (fields
   ``{stem}``, ``{name}``, ``{ext}`` (without the dot), ``{parent}`` (the
   folder's name) and ``{index}`` (1-based, in input order); Python format
   syntax), refuses two inputs that would write one output, checks the
   options once (:func:`surfcli.api.settings_from`,
   :func:`surfcli.api.preflight`) and makes the output folder.
3. :func:`run` renders in a process pool (``jobs`` workers, each warming the
   kernels once in its initializer and rendering with ``threads=1`` unless
   ``threads`` is given).  A file that fails is a row with its reason; a
   worker that dies (a crash, the OOM killer) breaks the pool: the files that
   were being rendered are retried one by one in a process of their own (the
   one that dies again is failed with the signal or exit status), the rest
   continue in a new pool.  With ``scheduler`` (``--scheduler tcp://HOST:PORT``) the tasks go
   to a Dask distributed cluster instead (:mod:`surfcli.cluster`: the inputs' bytes are sent, the
   images come back and are written here).

Resuming: next to every output ``NAME`` a sidecar ``.NAME.surfcli.json``
records the SHA-256 of the input file's bytes and of the options that change
the picture (every render option except ``threads`` and ``max_memory``, plus
``up``, ``crease``, ``color_by`` and surfcli's version; a texture or camera
given by value is hashed by its contents).  An output whose sidecar matches
is skipped unless ``force``.  The image and its sidecar are written
atomically (:class:`surfcli.output.Staged`), so an interrupted batch leaves
no half-written output and the next run picks up where it stopped.

This module imports only the standard library at import time.  The module
itself is callable (``surfcli.batch(...)`` is :func:`batch`), because the
package's attribute ``batch`` is this module once it is imported.
"""

from __future__ import annotations

import csv
import fnmatch
import glob
import hashlib
import io
import json
import math
import os
import re
import shutil
import signal
import sys
import time
import types
import warnings
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path

#: the extensions a folder's files must have to be rendered (surfcli.sources.meshfile.SUPPORTED)
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf", ".tri")
DEFAULT_NAME = "{stem}.png"
DEFAULT_TURNTABLE_NAME = "{stem}.gif"     # with turntable
NAME_FIELDS = ("stem", "name", "ext", "parent", "index")
COLUMNS = ("input", "output", "status", "error", "triangles", "seconds")
SIDECAR_VERSION = 1
#: options that do not change the picture, left out of the resume hash
UNHASHED = ("threads", "max_memory")
STOPPED = "not rendered: --fail-fast stopped the batch"
INTERRUPTED = "not rendered: the batch was interrupted"

_GLOB = re.compile(r"[*?\[]")

#: test-only: called in the worker with the input path just before it renders
_HOOK = None


class BatchError(ValueError):
    """Inputs, names or paths a batch cannot use, found before anything renders (a usage error)."""


# ---------------------------------------------------------------------------
# inputs

def _identity(p: Path):
    try:
        st = os.stat(p)
        return (st.st_dev, st.st_ino)
    except OSError:
        return os.path.abspath(p)


def _scan(root: Path, recursive: bool, notes: list) -> list[Path]:
    """A folder's mesh files, by name; with recursive its subfolders' too (depth first)."""
    found: list[Path] = []
    visited: set = set()

    def walk(folder: Path, top: bool):
        key = _identity(folder)
        if key in visited:
            return                      # a symlink back to a folder already searched
        visited.add(key)
        try:
            entries = sorted(os.scandir(folder), key=lambda e: e.name)
        except OSError as exc:
            if top:
                raise BatchError(f"{folder}: cannot read the folder ({exc.strerror or exc})") from None
            notes.append(f"{folder}: cannot read the folder ({exc.strerror or exc}); left out")
            return
        for entry in entries:
            path = Path(folder) / entry.name
            try:
                is_dir = entry.is_dir()
            except OSError:
                is_dir = False
            if Path(entry.name).suffix.lower() in MESH_SUFFIXES:
                found.append(path)      # (a folder with a mesh's name is a failure, not a crash)
            elif is_dir and recursive:
                walk(path, False)
    walk(root, True)
    return found


def _match(pattern: tuple, parts: tuple) -> bool:
    """Whether path components match pattern components (``**``: any number of folders)."""
    if not pattern:
        return not parts
    if pattern[0] == "**":
        return _match(pattern[1:], parts) or (bool(parts) and not parts[0].startswith(".")
                                              and _match(pattern, parts[1:]))
    if not parts:
        return False
    if parts[0].startswith(".") and not pattern[0].startswith("."):
        return False                    # as glob: wildcards do not match hidden names
    return fnmatch.fnmatchcase(parts[0], pattern[0]) and _match(pattern[1:], parts[1:])


def _recursive_glob(text: str) -> list[str]:
    """glob's ``**`` (any folders below), walking each folder once: a symlink loop is not followed
    again and again, and a file reached two ways is listed by its shortest path."""
    parts = Path(text).parts
    k = next(i for i, part in enumerate(parts) if _GLOB.search(part) or part == "**")
    base = Path(*parts[:k]) if k else Path(".")
    pattern = parts[k:]
    found, visited = [], set()
    level = [base]
    while level:                        # breadth first: the shortest path to a file comes first
        nxt = []
        for folder in level:
            key = _identity(folder)
            if key in visited:
                continue
            visited.add(key)
            try:
                entries = sorted(os.scandir(folder), key=lambda e: e.name)
            except OSError:
                continue
            for entry in entries:
                path = folder / entry.name
                rel = path.relative_to(base).parts
                if _match(pattern, rel):
                    found.append(str(path))
                try:
                    if entry.is_dir():
                        nxt.append(path)
                except OSError:
                    pass
        level = nxt
    return found


def collect(inputs, recursive: bool = False, notes: list | None = None) -> list[Path]:
    """The files that inputs name, in order, each once (see the module's docstring).

    A missing input, an empty folder and a pattern matching nothing are BatchErrors.
    notes collects warnings (unreadable subfolders).
    """
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    notes = [] if notes is None else notes
    found: list[Path] = []
    for item in inputs:
        text = os.fspath(item)
        if not text:
            raise BatchError("an input is an empty name")
        p = Path(text)
        if os.path.isdir(p):
            files = _scan(p, recursive, notes)
            if not files and p.suffix.lower() in MESH_SUFFIXES:
                files = [p]             # a folder named as a mesh file: its row fails ("Is a directory")
            if not files:
                hint = "" if recursive else " (--recursive searches its subfolders too)"
                raise BatchError(f"{text}: no mesh files ({', '.join(MESH_SUFFIXES)}) in this folder{hint}")
            found += files
        elif os.path.lexists(p):
            found.append(p)
        elif _GLOB.search(text):
            if recursive and "**" in Path(text).parts:
                matches = _recursive_glob(text)
            else:
                matches = sorted(glob.glob(text))
            files = [Path(m) for m in matches
                     if not os.path.isdir(m) or Path(m).suffix.lower() in MESH_SUFFIXES]
            if not files:
                raise BatchError(f"{text}: no file matches this pattern")
            found += files
        else:
            raise BatchError(f"{text}: no such file or folder")
    seen: set = set()
    unique = []
    for p in found:
        key = _identity(p)
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


# ---------------------------------------------------------------------------
# names

def name_fields(path: Path, index: int) -> dict:
    return {"stem": path.stem, "name": path.name, "ext": path.suffix[1:], "index": index,
            "parent": Path(os.path.abspath(path)).parent.name}


def output_name(template: str, path: Path, index: int) -> str:
    """The --name template filled in for one input (BatchError for a bad template)."""
    try:
        text = template.format(**name_fields(path, index))
    except KeyError as exc:
        raise BatchError(f"--name {template!r}: unknown field {{{exc.args[0]}}}; known: "
                         + ", ".join(f"{{{f}}}" for f in NAME_FIELDS)) from None
    except (IndexError, ValueError, AttributeError, TypeError) as exc:
        raise BatchError(f"--name {template!r}: {exc}") from None
    parts = Path(text).parts
    if not text or Path(text).is_absolute() or ".." in parts or not Path(text).name:
        raise BatchError(f"--name {template!r} gives {text!r} for {path}: an output must be a file name "
                         "inside the output folder")
    return text


# ---------------------------------------------------------------------------
# the options' hash

def _canon(v):
    if v is None or isinstance(v, (bool, int, str)):
        return v
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (tuple, list)):
        return [_canon(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _canon(x) for k, x in sorted(v.items(), key=lambda kv: str(kv[0]))}
    if isinstance(v, os.PathLike):
        return os.fspath(v)
    if hasattr(v, "dtype") and hasattr(v, "tobytes"):          # numpy arrays and scalars
        h = hashlib.sha256(v.tobytes()).hexdigest()
        return {"array": str(v.dtype), "shape": list(getattr(v, "shape", ())), "sha256": h}
    if is_dataclass(v):
        return {"type": type(v).__name__, **{f.name: _canon(getattr(v, f.name)) for f in fields(v)}}
    return repr(v)


def options_hash(settings, up, crease, color_by, turntable=None, fps=None) -> str:
    """SHA-256 of what decides the picture besides the input's bytes."""
    from . import __version__
    d = {f.name: _canon(getattr(settings, f.name)) for f in fields(settings) if f.name not in UNHASHED}
    d.update(up=up, crease=_canon(crease), color_by=color_by, surfcli=__version__)
    if turntable is not None:
        d.update(turntable=int(turntable), fps=float(fps))
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def file_hash(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()


def sidecar_path(output: Path) -> Path:
    """Where the resume record of an output lives: ``.NAME.surfcli.json`` beside it."""
    return output.with_name(f".{output.name}.surfcli.json")


def _record(side: Path) -> dict | None:
    try:
        d = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return d if isinstance(d, dict) else None


# ---------------------------------------------------------------------------
# the plan

@dataclass
class Task:
    index: int                  # 0-based position in input order
    input: Path
    output: Path


@dataclass
class Plan:
    tasks: list
    options: dict               # render_file's keywords (threads set)
    up: str
    crease: object
    color_by: str | None
    key: str                    # options_hash
    jobs: int
    force: bool = False
    fail_fast: bool = False
    manifest: Path | None = None
    contact_sheet: Path | None = None
    notes: list = field(default_factory=list)
    turntable: int | None = None            # frames: one turntable animation per file (surfcli.animation)
    fps: float = 24.0


def default_jobs() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _check_crease(crease):
    if crease is None or crease == "auto":
        return crease
    try:
        c = float(crease)
    except (TypeError, ValueError):
        raise ValueError(f"crease must be 'auto' or an angle in degrees, got {crease!r}") from None
    if not 0.0 <= c <= 180.0:
        raise ValueError(f"crease: {c:g} is not an angle from 0 to 180 degrees")
    return c


def plan(inputs, outdir, name: str | None = None, jobs: int | None = None, force: bool = False,
         fail_fast: bool = False, manifest=None, contact_sheet=None, recursive: bool = False,
         up: str = "auto", crease="auto", color_by=None, turntable: int | None = None, fps: float = 24.0,
         **render_options) -> Plan:
    """Everything checked and named, the output folder made; nothing rendered.

    turntable: frames of one turntable animation per file (as ``--turntable``; the name's extension
    picks the format: .gif .webp .apng .mp4 .webm; default name ``{stem}.gif``).
    Raises BatchError for inputs, names and paths, ValueError (or BudgetError) for options.
    """
    from . import api, output
    from .render import BudgetError  # noqa: F401  (raised by preflight)

    if up not in ("auto", "y", "z"):
        raise ValueError(f"up must be auto, y or z, got {up!r}")
    crease = _check_crease(crease)
    if color_by is not None and not isinstance(color_by, str):
        color_by = getattr(color_by, "text", color_by)
        if not isinstance(color_by, str):
            raise ValueError("color_by must be expression text in a batch (the workers compile it)")
    if jobs is None:
        jobs = default_jobs()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be a whole number of at least 1, got {jobs!r}")
    if name is None:
        name = DEFAULT_TURNTABLE_NAME if turntable is not None else DEFAULT_NAME
    if not isinstance(name, str):
        raise ValueError(f"name must be a str template, got {type(name).__name__}")
    if turntable is not None:
        from . import animation
        turntable = animation.check_frames(turntable)
        fps = animation.check_fps(fps)
        if render_options.get("camera") is not None:
            raise ValueError("a turntable moves the camera around the object; it cannot be combined with camera")
    options = dict(render_options)
    if options.get("threads") is None:
        options["threads"] = 1
    settings = api.settings_from(**options)
    if color_by is not None:
        from .sources.expression import compile_expression
        compile_expression(color_by, api.MESH_VALUES)          # ExpressionError now, not per file
        if settings.colormap is None:
            options["colormap"] = "viridis"
            settings = api.settings_from(**options)
    api.preflight(settings)

    notes: list = []
    files = collect(inputs, recursive, notes)
    outdir = Path(outdir)
    if os.path.exists(outdir) and not os.path.isdir(outdir):
        raise BatchError(f"{outdir}: the output folder exists and is not a folder")
    tasks, seen = [], {}
    inputs_by_id = {_identity(p): p for p in files}
    for i, src in enumerate(files):
        rel = output_name(name, src, i + 1)
        out = outdir / rel
        if turntable is not None:
            _check_animation(name, rel, out, turntable, settings)
        elif out.suffix.lower() not in output.IMAGE_FORMATS:
            raise BatchError(f"--name {name!r} gives {rel!r}: unsupported image type; supported: "
                             + ", ".join(output.IMAGE_FORMATS))
        if (turntable is None and settings.background[3:] and settings.background[3] < 1.0
                and out.suffix.lower() not in output.ALPHA_FORMATS):
            raise BatchError(f"{rel}: {out.suffix} images have no alpha channel for a transparent background; "
                             f"write {', '.join(output.ALPHA_FORMATS)}")
        key = os.path.normcase(os.path.abspath(out))
        if key in seen:
            other = seen[key]
            raise BatchError(f"{other.input} and {src} would both write {out}; give --name a template that "
                             "tells them apart, e.g. '{name}.png' or '{parent}-{stem}.png'")
        twin = inputs_by_id.get(_identity(out)) if os.path.exists(out) else None
        if twin is not None:
            raise BatchError(f"{out}: the output for {src} would overwrite the input file {twin}")
        task = Task(i, src, out)
        seen[key] = task
        tasks.append(task)
    extra = {}
    for option, path, kind in (("--manifest", manifest, "manifest"), ("--contact-sheet", contact_sheet, "image")):
        if path is None:
            continue
        p = Path(path)
        ext = p.suffix.lower()
        allowed = output.MANIFEST_FORMATS if kind == "manifest" else output.IMAGE_FORMATS
        if ext not in allowed:
            raise BatchError(f"{option} {path}: unsupported type ({p.suffix or 'no extension'}); "
                             f"supported: {', '.join(allowed)}")
        k = os.path.normcase(os.path.abspath(p))
        if k in seen:
            raise BatchError(f"{option} {path} is also the output for {seen[k].input}")
        if os.path.exists(p) and _identity(p) in inputs_by_id:
            raise BatchError(f"{option} {path} would overwrite an input file")
        extra[option] = p
    if extra.get("--manifest") is not None and extra.get("--contact-sheet") is not None:
        if os.path.abspath(extra["--manifest"]) == os.path.abspath(extra["--contact-sheet"]):
            raise BatchError("--manifest and --contact-sheet name the same file")
    # the folders, made last: nothing above failed
    folders = dict.fromkeys([outdir] + [t.output.parent for t in tasks] + [p.parent for p in extra.values()])
    for folder in folders:
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError as exc:
            raise BatchError(f"{folder}: cannot create the output folder ({exc.strerror or exc})") from None
        if not os.path.isdir(folder):
            raise BatchError(f"{folder}: not a folder")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise BatchError(f"{folder}: the output folder is not writable")
    for option, p in extra.items():
        try:
            output.check_output_path(p, "manifest" if option == "--manifest" else "image")
        except ValueError as exc:
            raise BatchError(f"{option}: {exc}") from None
    return Plan(tasks, options, up, crease, color_by, options_hash(settings, up, crease, color_by, turntable, fps),
                min(jobs, max(1, len(tasks))), force, fail_fast, extra.get("--manifest"),
                extra.get("--contact-sheet"), notes, turntable, fps)


def _check_animation(name: str, rel, out: Path, frames: int, settings) -> None:
    """A batch turntable's output: one animation file per input (not a frame template)."""
    from . import animation
    if animation.is_template(out):
        raise BatchError(f"--name {name!r} gives {rel!r}: a batch writes one animation per file; name it "
                         ".gif, .webp, .apng, .mp4 or .webm (a frame template's {index} is the file's here)")
    ext = out.suffix.lower()
    if ext not in animation.ANIMATION_FORMATS:
        raise BatchError(f"--name {name!r} gives {rel!r}: unsupported animation type; supported: "
                         + ", ".join(animation.ANIMATION_FORMATS))
    if ext in animation.VIDEO_FORMATS:
        try:
            animation.video_backend()               # imageio-ffmpeg (surfcli[video]) installed?
        except ValueError as exc:
            raise BatchError(str(exc)) from None
    if settings.background[3:] and settings.background[3] < 1.0 and not animation.alpha_ok(out):
        raise BatchError(f"{rel}: this format has no alpha channel for a transparent background; write .webp "
                         "or .apng")


# ---------------------------------------------------------------------------
# the workers

_STARTED = None         # in a worker: the shared array of started tasks


def _init_worker(started=None):
    """A worker's start: Ctrl-C is the parent's to handle, Python's warnings are dropped (a file's
    surfcli warnings are returned with its row), the kernels warmed."""
    global _STARTED
    _STARTED = started
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import warnings
    warnings.simplefilter("ignore")
    from .kernels import warm
    warm.ensure_compiled()
    from . import api  # noqa: F401  (the renderer's modules, imported once)


def _without_prefix(text: str, prefixes) -> str:
    for prefix in prefixes:
        if text.startswith(prefix):
            return text[len(prefix):]
    return text


def _reason(exc: BaseException, src: Path) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        text = exc.strerror
    else:
        text = str(exc).splitlines()[0] if str(exc) else ""
        text = " ".join(text.split())[:300] or type(exc).__name__
    for prefix in (f"{src}: ", f"{os.path.abspath(src)}: "):
        if text.startswith(prefix):
            text = text[len(prefix):]
    if isinstance(exc, MemoryError):
        text = f"out of memory ({text})" if text != "MemoryError" else "out of memory"
    return text


def _stale_temps(out: Path) -> None:
    """Remove the temporary files a killed writer of out left (output.py's mkstemp names)."""
    names = (out.name, sidecar_path(out).name)
    try:
        entries = os.listdir(out.parent)
    except OSError:
        return
    for name in names:
        pattern = re.compile(re.escape(f".{name}.") + r"[A-Za-z0-9_]{8}" + re.escape(Path(name).suffix) + "$")
        for entry in entries:
            if pattern.match(entry):
                try:
                    os.unlink(out.parent / entry)
                except OSError:
                    pass


def sidecar_record(task: Task, digest: str, key: str, triangles) -> dict:
    """The resume record written beside an output (see the module's docstring)."""
    from . import __version__
    return {"surfcli": __version__, "version": SIDECAR_VERSION, "input": os.path.abspath(task.input),
            "input_sha256": digest, "options_sha256": key, "triangles": triangles}


def render_one(task: Task, p: Plan) -> dict:
    """Render (or skip) one file; a failure is a result, never an exception."""
    if _STARTED is not None:
        _STARTED[task.index] = 1
    t = time.perf_counter()
    row = {"status": "failed", "error": "", "triangles": None}
    try:
        digest = file_hash(task.input)
        side = sidecar_path(task.output)
        if not p.force and os.path.isfile(task.output):
            rec = _record(side)
            if rec and rec.get("input_sha256") == digest and rec.get("options_sha256") == p.key:
                row.update(status="skipped", triangles=rec.get("triangles"))
                return row
        _stale_temps(task.output)
        if _HOOK is not None:
            _HOOK(task.input)
        from . import api, output
        from .notices import SurfcliWarning
        with warnings.catch_warnings(record=True) as caught:     # (the file's warnings go to the parent)
            warnings.simplefilter("ignore")
            warnings.simplefilter("always", SurfcliWarning)
            if p.turntable is not None:
                frame = api.turntable(task.input, frames=p.turntable, output=task.output, fps=p.fps,
                                      keep="first", up=p.up, crease=p.crease, color_by=p.color_by,
                                      **p.options)[0]
            else:
                frame = api.render_file(task.input, up=p.up, crease=p.crease, color_by=p.color_by, **p.options)
        prefixes = (f"{task.input}: ", f"{os.path.abspath(task.input)}: ")
        notes = list(dict.fromkeys(_without_prefix(str(w.message), prefixes) for w in caught))
        if notes:
            row["warnings"] = notes
        triangles = int(frame.stats.get("triangles", frame.mesh.n_faces if frame.mesh is not None else 0))
        rec = sidecar_record(task, digest, p.key, triangles)
        if p.turntable is not None:             # (the animation is written, atomically, by turntable)
            output.write_json(side, rec)
        else:
            with output.Staged() as stage:
                output.write_image(task.output, frame.color, stage=stage)
                output.write_json(side, rec, stage=stage)
        row.update(status="rendered", triangles=triangles)
    except Exception as exc:  # noqa: BLE001 - every failure is the file's row
        row["error"] = _reason(exc, task.input)
    finally:
        row["seconds"] = time.perf_counter() - t
    return row


def _work(task: Task, p: Plan) -> dict:
    return render_one(task, p)


def _isolated_child(conn, task, p):
    _init_worker()
    conn.send(render_one(task, p))
    conn.close()


def _isolated(ctx, task: Task, p: Plan) -> dict:
    """Render one file in a process of its own; its death is the file's failure."""
    recv, send = ctx.Pipe(duplex=False)
    t = time.perf_counter()
    proc = ctx.Process(target=_isolated_child, args=(send, task, p), daemon=True)
    proc.start()
    send.close()
    result = None
    try:
        result = recv.recv()
    except EOFError:
        pass
    proc.join()
    if result is not None:
        return result
    code = proc.exitcode
    if code is not None and code < 0:
        try:
            how = f"signal {-code}, {signal.Signals(-code).name}"
        except ValueError:
            how = f"signal {-code}"
    else:
        how = f"exit status {code}"
    return {"status": "failed", "error": f"the worker process died while rendering it ({how})",
            "triangles": None, "seconds": time.perf_counter() - t}


def _context():
    import multiprocessing
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods and sys.platform != "darwin" else "spawn")


# ---------------------------------------------------------------------------
# progress

class Progress:
    """'done/total [#####.....] N failed, R files/s' redrawn on one line of a terminal stream."""

    def __init__(self, total: int, stream=None, bar: bool = False, report: bool = True):
        self.total, self.stream = total, stream or sys.stderr
        self.bar, self.report = bar, report
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self._shown = False

    def _line(self) -> str:
        rate = self.done / max(time.perf_counter() - self.t0, 1e-9)
        width = max(10, min(40, shutil.get_terminal_size((80, 20)).columns - 50))
        filled = int(width * self.done / max(self.total, 1))
        failed = f", {self.failed} failed" if self.failed else ""
        return f"{self.done}/{self.total} [{'#' * filled}{'.' * (width - filled)}]{failed}, {rate:.1f} files/s"

    def draw(self) -> None:
        if self.bar:
            self.stream.write("\r\x1b[K" + self._line())
            self.stream.flush()
            self._shown = True

    def clear(self) -> None:
        if self._shown:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self._shown = False

    def message(self, text: str) -> None:
        if self.report:
            self.clear()
            self.stream.write(text + "\n")
            self.stream.flush()
            self.draw()

    def step(self, row: dict) -> None:
        self.done += 1
        for note in row.get("warnings", ()):
            self.message(f"{row['input']}: warning: {note}")
        if row["status"] == "failed":
            self.failed += 1
            self.message(f"{row['input']}: {row['error']}")     # (and the bar again, under it)
            if self.report:
                return
        self.draw()

    def close(self) -> None:
        self.clear()


# ---------------------------------------------------------------------------
# running

def _row(task: Task, result: dict | None, why: str = STOPPED) -> dict:
    r = {"input": str(task.input), "output": str(task.output), "status": "skipped", "error": why,
         "triangles": None, "seconds": 0.0}
    if result is not None:
        r.update(result)
        r["seconds"] = round(float(r["seconds"]), 4)
        r["error"] = r.get("error") or ""
    return r


def run(p: Plan, bar: bool = False, report: bool = False, stream=None, scheduler: str | None = None) -> list[dict]:
    """Render a plan; the manifest rows, in input order (also written to p.manifest).

    scheduler: the address of a Dask distributed scheduler (``tcp://HOST:PORT``) to render on
    instead of a local process pool (:mod:`surfcli.cluster`; ClusterError if it cannot be used).
    """
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    progress = Progress(len(p.tasks), stream, bar=bar, report=report)
    for note in p.notes:
        progress.message(f"warning: {note}")
    results: dict[int, dict] = {}
    ctx = _context()
    stop = False

    def finish(task, result):
        nonlocal stop
        results[task.index] = result
        progress.step(_row(task, result))
        if result["status"] == "failed" and p.fail_fast:
            stop = True

    pending = list(p.tasks)
    interrupted = False
    if scheduler is not None:
        from . import cluster
        cluster.check()                   # dask missing: ClusterError before anything is shown
        progress.draw()
        try:
            interrupted = cluster.run(p, scheduler, finish, lambda: stop)
        except BaseException:
            progress.close()
            raise
        pending = []
    else:
        progress.draw()
    while pending and not stop and not interrupted:
        started = ctx.Array("b", len(p.tasks), lock=False)
        pool = ProcessPoolExecutor(max_workers=min(p.jobs, len(pending)), mp_context=ctx,
                                   initializer=_init_worker, initargs=(started,))
        broken = False
        futures = {}
        try:
            futures = {pool.submit(_work, t, p): t for t in pending}
            waiting = set(futures)
            while waiting and not stop:
                done, waiting = wait(waiting, return_when=FIRST_COMPLETED)
                for fut in sorted(done, key=lambda f: futures[f].index):
                    try:
                        result = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    finish(futures[fut], result)
                if broken:
                    break
        except KeyboardInterrupt:
            interrupted = True            # the workers ignore SIGINT: the renders under way finish
        finally:
            while True:
                try:
                    pool.shutdown(wait=True, cancel_futures=True)
                    break
                except KeyboardInterrupt:
                    interrupted = True
        # results that landed while stopping (fail-fast, Ctrl-C: the renders under way finish)
        for fut, t in futures.items():
            if t.index not in results and fut.done() and not fut.cancelled() and fut.exception() is None:
                finish(t, fut.result())
        pending = [t for t in pending if t.index not in results]
        if broken and not stop and not interrupted:
            suspects = [t for t in pending if started[t.index]] or pending[:1]
            try:
                for t in suspects:                    # one at a time, each in a process of its own
                    if stop:
                        break
                    finish(t, _isolated(ctx, t, p))
            except KeyboardInterrupt:
                interrupted = True
            pending = [t for t in pending if t.index not in results]
    progress.close()
    why = INTERRUPTED if interrupted else STOPPED
    rows = [_row(t, results.get(t.index), why) for t in p.tasks]
    _write_manifest(p, rows)
    if interrupted:
        if report:
            progress.message(f"interrupted: {summary(rows)}")
        raise KeyboardInterrupt
    if p.contact_sheet is not None:
        write_contact_sheet(p.contact_sheet, rows)
    return rows


def summary(rows: list[dict], seconds: float | None = None) -> str:
    counts = {s: sum(r["status"] == s for r in rows) for s in ("rendered", "skipped", "failed")}
    text = f"rendered {counts['rendered']}, skipped {counts['skipped']}, failed {counts['failed']}"
    stopped = sum(r["error"] == STOPPED for r in rows)
    if stopped:
        text += f" ({stopped} not rendered after the failure: --fail-fast)"
    unrun = sum(r["error"] == INTERRUPTED for r in rows)
    if unrun:
        text += f" ({unrun} not rendered)"
    if seconds is not None:
        text += f" in {seconds:.1f} s"
    return text


# ---------------------------------------------------------------------------
# manifest and contact sheet

def _write_manifest(p: Plan, rows: list[dict]) -> None:
    if p.manifest is None:
        return
    from . import output
    if p.manifest.suffix.lower() == ".json":
        output.write_json(p.manifest, rows)
        return
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r[k] is None else r[k]) for k in COLUMNS})
    data = buf.getvalue().encode("utf-8")
    output._atomic_write(p.manifest, lambda f: f.write(data))


TILE = (160, 120)
LABEL = 20
PAD = 6
FONT = 11


def _thumbnail(path: str, tw: int, th: int):
    import numpy as np
    from PIL import Image, UnidentifiedImageError
    try:
        img = Image.open(path)             # (an animation: its first frame)
        img.load()
    except UnidentifiedImageError:         # a video: its first frame through imageio-ffmpeg
        import imageio.v3 as iio
        img = Image.fromarray(np.asarray(iio.imread(path, index=0))[..., :3])
    if img.mode in ("RGBA", "LA", "P"):
        img = img.convert("RGBA")
        white = Image.new("RGBA", img.size, (255, 255, 255, 255))
        img = Image.alpha_composite(white, img)
    img = img.convert("RGB")
    img.thumbnail((tw, th), Image.LANCZOS)
    return np.asarray(img)


def _cross(tile, color) -> None:
    import numpy as np
    h, w = tile.shape[:2]
    m = min(h, w) // 5
    n = 4 * max(h, w)
    t = np.linspace(0.0, 1.0, n)
    for x0, y0, x1, y1 in ((m, m, w - 1 - m, h - 1 - m), (w - 1 - m, m, m, h - 1 - m)):
        xs = np.rint(x0 + (x1 - x0) * t).astype(int)
        ys = np.rint(y0 + (y1 - y0) * t).astype(int)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                tile[np.clip(ys + dy, 0, h - 1), np.clip(xs + dx, 0, w - 1)] = color


def write_contact_sheet(path, rows: list[dict], tile=TILE) -> tuple[int, int]:
    """A grid of thumbnails (ceil(sqrt(n)) columns) with each input's file name under its tile;
    a failed file's tile is a red cross with "failed", a file not rendered is grey.  Returns (w, h)."""
    import numpy as np
    from . import output, text
    tw, th = tile
    n = max(1, len(rows))
    cols = math.ceil(math.sqrt(n))
    nrows = math.ceil(n / cols)
    width, height = cols * (tw + PAD) + PAD, nrows * (th + LABEL + PAD) + PAD
    sheet = np.full((height, width, 3), 255, np.uint8)
    red = (0.85, 0.1, 0.1)
    for i, r in enumerate(rows):
        x0 = PAD + (i % cols) * (tw + PAD)
        y0 = PAD + (i // cols) * (th + LABEL + PAD)
        cell = sheet[y0:y0 + th, x0:x0 + tw]
        thumb = None
        if r["status"] in ("rendered", "skipped") and r["error"] not in (STOPPED, INTERRUPTED):
            try:
                thumb = _thumbnail(r["output"], tw, th)
            except Exception:  # noqa: BLE001 - an unreadable output is drawn as missing
                thumb = None
        if thumb is not None:
            oy, ox = (th - thumb.shape[0]) // 2, (tw - thumb.shape[1]) // 2
            cell[oy:oy + thumb.shape[0], ox:ox + thumb.shape[1]] = thumb
        elif r["status"] == "failed":
            cell[:] = (252, 232, 232)
            _cross(cell, (217, 26, 26))
            text.draw(sheet, "failed", x0 + tw / 2, y0 + th / 2, FONT + 3, red, anchor="mm", halo=(1, 1, 1))
        else:
            cell[:] = (225, 225, 225)
            text.draw(sheet, "not rendered", x0 + tw / 2, y0 + th / 2, FONT, (0.4, 0.4, 0.4), anchor="mm")
        label = text.fit(text.clean(Path(r["input"]).name), FONT, tw - 4)
        color = red if r["status"] == "failed" else (0.0, 0.0, 0.0)
        if label:
            text.draw(sheet, label, x0 + tw / 2, y0 + th + LABEL / 2, FONT, color, anchor="mm")
    output.write_image(path, sheet)
    return width, height


# ---------------------------------------------------------------------------
# the call

def batch(inputs, outdir, name: str | None = None, jobs: int | None = None, progress: bool = False,
          force: bool = False, fail_fast: bool = False, manifest=None, contact_sheet=None,
          recursive: bool = False, up: str = "auto", crease="auto", color_by=None,
          turntable: int | None = None, fps: float = 24.0, scheduler: str | None = None,
          **render_options) -> list[dict]:
    """Render every mesh file that inputs name into outdir, as ``surfcli batch`` does.

    inputs: a path, a folder or a glob pattern, or a list of them.  name: the output template
    (see the module's docstring; default ``{stem}.png``, with turntable ``{stem}.gif``).  turntable:
    frames of one turntable animation per file, at fps (as ``--turntable``, ``--fps``).
    jobs: worker processes (default: the cores).  progress: a
    progress bar on stderr (when it is a terminal), the failures and a summary line.
    Every other keyword is a render option (:func:`surfcli.render_file`'s).  Returns one dict
    per input, in input order: input, output, status ("rendered", "skipped", "failed"),
    error, triangles, seconds.  BatchError (a ValueError) for unusable inputs or names.
    scheduler: a Dask distributed scheduler's address (``tcp://HOST:PORT``) to render on instead of
    local processes (``pip install "surfcli[dask]"``; :class:`surfcli.cluster.ClusterError` if dask is
    missing or the scheduler cannot be reached).
    """
    t0 = time.perf_counter()
    p = plan(inputs, outdir, name=name, jobs=jobs, force=force, fail_fast=fail_fast, manifest=manifest,
             contact_sheet=contact_sheet, recursive=recursive, up=up, crease=crease, color_by=color_by,
             turntable=turntable, fps=fps, **render_options)
    rows = run(p, bar=progress and sys.stderr.isatty(), report=progress, scheduler=scheduler)
    if progress:
        sys.stderr.write(summary(rows, time.perf_counter() - t0) + "\n")
    return rows


class _CallableModule(types.ModuleType):
    def __call__(self, *args, **kwargs):
        return batch(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
