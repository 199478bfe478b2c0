"""Helpers shared by the benchmark scripts (argument parsing, our-side import,
mesh loading, output).  Not part of the surfcli package."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

BENCH_DIR = Path(__file__).resolve().parent
REPO = BENCH_DIR.parent
DEFAULT_MESH = Path(__file__).resolve().parents[2] / "shared/meshes/bunny.ply"
OUT_DIR = BENCH_DIR / "out"            # git-ignored; images written by the benchmarks


def use_repo_surfcli() -> None:
    """Put the repository root first on sys.path so the working tree is measured."""
    root = str(REPO)
    if root not in sys.path:
        sys.path.insert(0, root)


def import_ours(*names: str):
    """Import surfcli (and the given submodules); (module, None) or (None, reason)."""
    use_repo_surfcli()
    try:
        import importlib
        mod = importlib.import_module("surfcli")
        for name in names:
            importlib.import_module(f"surfcli.{name}")
        return mod, None
    except Exception as exc:      # ImportError, or an error inside a half-written module
        return None, f"`import surfcli` failed ({type(exc).__name__}: {exc})"


def skip_ours(reason: str) -> None:
    print(f"[skip] surfcli side: {reason}; running the peer side only.", flush=True)


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = text.lower().split("x")
        w, h = int(w), int(h)
        if w <= 0 or h <= 0:
            raise ValueError
        return w, h
    except ValueError:
        raise SystemExit(f"bad size {text!r}: expected WIDTHxHEIGHT, e.g. 1920x1080")


def load_mesh(path: Path, subdivide: int):
    """(vertices (n,3) float64, faces (m,3) int32) of `path` subdivided `subdivide` times."""
    import trimesh
    path = Path(path)
    if not path.exists():
        raise SystemExit(f"mesh not found: {path} (use --mesh)")
    t0 = time.perf_counter()
    tm = trimesh.load(str(path), force="mesh")
    for _ in range(subdivide):
        tm = tm.subdivide()
    v = np.ascontiguousarray(tm.vertices, dtype=np.float64)
    f = np.ascontiguousarray(tm.faces, dtype=np.int32)
    print(f"mesh: {path.name} subdivided {subdivide}x -> {len(f):,} triangles, "
          f"{len(v):,} vertices ({time.perf_counter() - t0:.1f} s to build)", flush=True)
    return v, f


def fmt_ratio(x) -> str:
    return "n/a" if x is None else f"{x:.2f}x"


def write_json(path, data: dict) -> None:
    if path:
        Path(path).write_text(json.dumps(data, indent=2, default=_jsonable))


def _jsonable(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, Path):
        return str(o)
    return str(o)


def save_png(path: Path, image: np.ndarray) -> None:
    try:
        import imageio.v3 as iio
        path.parent.mkdir(parents=True, exist_ok=True)
        iio.imwrite(path, image)
        print(f"  wrote {path}")
    except Exception as exc:
        print(f"  (could not write {path}: {exc})")
