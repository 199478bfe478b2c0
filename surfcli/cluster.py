"""Running a planned batch on an existing Dask distributed cluster (``surfcli batch --scheduler``).

No shared file system is assumed.  The client reads every input together with
the files it names in its folder (:func:`companions`: an OBJ's ``mtllib``
files and their ``map_*`` textures, a .gltf's ``uri`` buffers and images; a
.glb, .ply, .stl, .off or .tri is self-contained) and sends the bytes.  A
worker writes them into a private temporary folder, renders there with
:func:`surfcli.batch.render_one` (so the row, its warnings and its failure
text are the ones a local batch gives), and returns the row with the encoded
image's bytes (written by :func:`surfcli.output.write_image`, so the file is
the same as a local batch's); the temporary folder is then removed.  The
client writes the image and its sidecar, atomically (:class:`surfcli.output.Staged`).

Resuming is decided by the client before submitting: a file whose sidecar
matches never goes to the cluster.  The client keeps at most ``2 x`` the
workers' threads (at least 4) tasks in flight and submits the next file as a
result comes back, so its memory stays flat over a batch of any length.

A file's exception is its row; a worker that dies while rendering it
(distributed's KilledWorker, a lost connection) is that file's failed row.

Needs ``pip install "surfcli[dask]"`` (dask and distributed).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from urllib.parse import unquote

from . import batch as _batch

INSTALL = 'pip install "surfcli[dask]"'
CONNECT_TIMEOUT = "3s"


class ClusterError(RuntimeError):
    """The cluster cannot be used (dask missing, the scheduler unreachable): a one-line message."""


def _distributed():
    try:
        import distributed
    except ImportError:
        raise ClusterError(f"--scheduler needs dask and distributed: {INSTALL}") from None
    return distributed


def check() -> None:
    """ClusterError unless dask and distributed can be imported."""
    _distributed()


def connect(address: str):
    """A distributed.Client for address, or ClusterError within a few seconds."""
    distributed = _distributed()
    try:
        return distributed.Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise ClusterError(f"cannot reach the Dask scheduler at {address}: {reason}") from None


# ---------------------------------------------------------------------------
# what an input names

def _inside(folder: Path, rel: str) -> str | None:
    """rel as a relative path inside folder naming an existing file, or None."""
    rel = rel.strip().strip('"').replace("\\", "/")
    if not rel or rel.startswith("/") or re.match(r"^[A-Za-z]:", rel):
        return None
    parts = [p for p in rel.split("/") if p not in ("", ".")]
    if not parts or ".." in parts:
        return None
    rel = "/".join(parts)
    return rel if (folder / rel).is_file() else None


def _names(rest: str) -> list[str]:
    """The candidate file names of an OBJ/MTL statement's arguments: the whole text, and its words."""
    rest = rest.strip()
    return [rest] + rest.split() if rest else []


def companions(path: Path) -> list[str]:
    """The files in path's folder (or below it) that path names, as relative paths ('/'-separated)."""
    folder = Path(path).parent
    ext = Path(path).suffix.lower()
    found: dict[str, None] = {}
    if ext == ".obj":
        for line in _lines(path):
            if line[:6].lower() == "mtllib" and line[6:7].isspace():
                for name in _names(line[6:]):
                    rel = _inside(folder, name)
                    if rel is not None and rel not in found:
                        found[rel] = None
                        sub = Path(rel).parent
                        for tex in _mtl_maps(folder / rel):
                            t = _inside(folder, str(sub / tex) if str(sub) != "." else tex)
                            if t is not None:
                                found.setdefault(t)
    elif ext == ".gltf":
        try:
            doc = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            doc = None
        if isinstance(doc, dict):
            for key in ("buffers", "images"):
                for item in doc.get(key) or ():
                    uri = item.get("uri") if isinstance(item, dict) else None
                    if isinstance(uri, str) and not uri.startswith("data:"):
                        rel = _inside(folder, unquote(uri))
                        if rel is not None:
                            found.setdefault(rel)
    return list(found)


def _lines(path: Path):
    try:
        with open(path, "r", encoding="utf-8", errors="replace") as f:
            for line in f:
                yield line.strip()
    except OSError:
        return


def _mtl_maps(mtl: Path) -> list[str]:
    out = []
    for line in _lines(mtl):
        word = line.split(None, 1)
        if len(word) == 2 and (word[0].lower().startswith("map_") or word[0].lower() in ("bump", "disp", "decal")):
            out += _names(word[1])
    return out


def payload(path: Path) -> dict:
    """{relative name: bytes} of an input and its companions (the input under its own name)."""
    path = Path(path)
    files = {path.name: path.read_bytes()}
    for rel in companions(path):
        if rel != path.name:
            files[rel] = (path.parent / rel).read_bytes()
    return files


# ---------------------------------------------------------------------------
# the worker's side

_WARM = False


def _warm():
    global _WARM
    if not _WARM:
        from .kernels import warm
        warm.ensure_compiled()
        from . import api  # noqa: F401
        _WARM = True


def render_remote(index: int, name: str, files: dict, out_name: str, p,
                  folder: str) -> tuple[dict, bytes | None]:
    """On a worker: render one input from its bytes; (row, the encoded image or None).

    folder: the input's folder on the client, which the row's messages name instead of the
    worker's temporary one."""
    _warm()
    tmp = tempfile.mkdtemp(prefix="surfcli-dask-")
    try:
        src_dir = Path(tmp) / "in"
        out_dir = Path(tmp) / "out"
        out_dir.mkdir()
        for rel, data in files.items():
            dest = src_dir / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_bytes(data)
        task = _batch.Task(index, src_dir / name, out_dir / out_name)
        row = _batch.render_one(task, p)
        image = task.output.read_bytes() if row["status"] == "rendered" else None
        # the messages name the client's file, not the temporary one
        def local(text: str) -> str:
            return text.replace(str(src_dir), folder).replace(str(out_dir), folder).replace(tmp, folder)
        if row.get("error"):
            row["error"] = local(row["error"])
        if row.get("warnings"):
            row["warnings"] = [local(w) for w in row["warnings"]]
        return row, image
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# ---------------------------------------------------------------------------
# the client's side

def _portable(p):
    """The plan a worker needs: no task list, no manifest, and a texture or camera given as a client
    path sent by value (it is loaded here, where the file is)."""
    from . import api
    options = dict(p.options)
    for key in ("texture", "camera"):
        value = options.get(key)
        if isinstance(value, (str, os.PathLike)):
            settings = api.settings_from(**{key: value})
            loaded = getattr(settings, key)
            if not isinstance(loaded, str):
                options[key] = loaded
    return replace(p, tasks=[], manifest=None, contact_sheet=None, notes=[], options=options, force=True)


def _skip_or_read(task, p) -> tuple[dict | None, str | None, dict | None]:
    """(a finished row, or None; the input's SHA-256; its payload)."""
    t = time.perf_counter()
    try:
        digest = _batch.file_hash(task.input)
        if not p.force and os.path.isfile(task.output):
            rec = _batch._record(_batch.sidecar_path(task.output))
            if rec and rec.get("input_sha256") == digest and rec.get("options_sha256") == p.key:
                return ({"status": "skipped", "error": "", "triangles": rec.get("triangles"),
                         "seconds": time.perf_counter() - t}, digest, None)
        return None, digest, payload(task.input)
    except Exception as exc:  # noqa: BLE001 - an unreadable input is its row
        return ({"status": "failed", "error": _batch._reason(exc, task.input), "triangles": None,
                 "seconds": time.perf_counter() - t}, None, None)


def _store(task, p, digest: str, row: dict, image: bytes) -> dict:
    """Write a worker's image and its sidecar beside each other, atomically."""
    from . import output
    try:
        _batch._stale_temps(task.output)
        rec = _batch.sidecar_record(task, digest, p.key, row["triangles"])
        with output.Staged() as stage:
            output._atomic_write(task.output, lambda f: f.write(image), stage)
            output.write_json(_batch.sidecar_path(task.output), rec, stage=stage)
    except Exception as exc:  # noqa: BLE001
        row = dict(row, status="failed", error=_batch._reason(exc, task.output))
    return row


def _died(exc: BaseException) -> str:
    text = " ".join(str(exc).split())[:200]
    return f"the worker process died while rendering it ({type(exc).__name__}{': ' + text if text else ''})"


def in_flight(client) -> int:
    """How many tasks to keep submitted: 2 x the workers' threads, at least 4."""
    try:
        threads = sum(client.nthreads().values())
    except Exception:  # noqa: BLE001
        threads = 0
    return max(4, 2 * threads)


def run(p, address: str, finish, is_stopped) -> bool:
    """Render p's tasks on the cluster at address; finish(task, result) for each; True if interrupted.

    Called by :func:`surfcli.batch.run`, which keeps the progress, the rows and the manifest.
    """
    distributed = _distributed()
    from distributed.comm import CommClosedError
    client = connect(address)
    interrupted = False
    futures: dict = {}
    try:
        remote = client.scatter(_portable(p), broadcast=True) if p.tasks else None
        limit = in_flight(client)
        pending = iter(p.tasks)
        digests: dict = {}
        queue = distributed.as_completed(loop=client.loop)

        def submit_next() -> bool:
            for task in pending:
                if is_stopped():
                    return False
                row, digest, files = _skip_or_read(task, p)
                if row is not None:
                    finish(task, row)
                    continue
                digests[task.index] = digest
                fut = client.submit(render_remote, task.index, task.input.name, files, task.output.name,
                                    remote, str(task.input.parent), key=f"surfcli-{task.index}-{os.urandom(4).hex()}", pure=False)
                futures[fut] = task
                queue.add(fut)
                return True
            return False

        try:
            for _ in range(limit):
                if not submit_next():
                    break
            for fut in queue:
                task = futures.pop(fut)
                try:
                    row, image = fut.result()
                except (distributed.KilledWorker, CommClosedError, OSError) as exc:
                    row, image = {"status": "failed", "error": _died(exc), "triangles": None, "seconds": 0.0}, None
                except Exception as exc:  # noqa: BLE001 - anything else the cluster raises
                    row, image = {"status": "failed", "error": _batch._reason(exc, task.input),
                                  "triangles": None, "seconds": 0.0}, None
                if image is not None:
                    row = _store(task, p, digests.pop(task.index), row, image)
                digests.pop(task.index, None)
                finish(task, row)
                del fut
                if is_stopped():
                    break
                submit_next()
        except KeyboardInterrupt:
            interrupted = True
        # stopping (--fail-fast, Ctrl-C): what is still in flight is cancelled
        if futures:
            try:
                client.cancel(list(futures))
            except Exception:  # noqa: BLE001
                pass
            futures.clear()
    finally:
        try:
            client.close(timeout=5)
        except Exception:  # noqa: BLE001
            pass
    return interrupted
