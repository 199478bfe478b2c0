"""surfcli batch against a shell loop of surfcli render: 24 mesh files, whole processes.

    python benchmarks/bench_batch.py [--repeats 3] [--size 800x600] [--json FILE]

The files: the shared meshes (/work/shared/meshes: bunny, fandisk, torus,
suzanne, capsule, fuze, cycloidal, Duck, busted) and subdivided copies of
them (trimesh ``subdivide()``, once for each, twice for the small ones),
written to a temporary folder at run time: 24 files, 1k to 260k triangles.

Sides, alternating, order rotated every repeat, each timed spawn to exit
(``peers.run_once``):

* batch: ``surfcli batch DIR -o OUT --jobs 2 --force`` (``--force``: every
  repeat renders every file instead of resuming);
* loop: ``sh -c 'for f; do surfcli render "$f" -o OUT/...; done'``, one
  process per file, each using every core (the render default);
* ``--jobs 1`` against ``--jobs 2``.

Both render at --size (default 800x600) with the render defaults otherwise.
The issue's target: batch at most 0.5x the loop's time.  Printed: the median
times and the ratios.
"""

from __future__ import annotations

import argparse
import os
import shlex
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_process  # noqa: E402
import common  # noqa: E402
import peers   # noqa: E402

MESHES = common.REPO.parent / "shared" / "meshes"
BASE = ("bunny.ply", "fandisk.obj", "torus.STL", "suzanne.ply", "capsule.obj", "fuze.obj", "cycloidal.ply",
        "Duck.glb", "busted.STL")
COMPANIONS = ("capsule.mtl", "capsule0.jpg", "fuze.obj.mtl", "fuze uv.jpg")
TWICE = ("fandisk.obj", "torus.STL", "suzanne.ply", "fuze.obj", "Duck.glb", "busted.STL")
N_FILES = 24


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per side")
    ap.add_argument("--size", default="800x600")
    ap.add_argument("--meshes", type=Path, default=MESHES)
    ap.add_argument("--json", default=None)
    return ap.parse_args(argv)


def make_files(src: Path, folder: Path) -> list[Path]:
    """The 24 inputs: the meshes, and their subdivided copies as PLY."""
    import trimesh
    files = []
    for name in BASE + COMPANIONS:
        if (src / name).exists():
            shutil.copy(src / name, folder / name)
    files = [folder / n for n in BASE if (folder / n).exists()]
    for name in BASE:
        if len(files) >= N_FILES or not (src / name).exists():
            continue
        mesh = trimesh.load(src / name, force="mesh")
        for k in (1, 2) if name in TWICE else (1,):
            if len(files) >= N_FILES:
                break
            mesh = mesh.subdivide()
            out = folder / f"{Path(name).stem}-sub{k}.ply"
            mesh.export(out)
            files.append(out)
    return files


def main(argv=None) -> dict:
    args = parse_args(argv)
    w, h = common.parse_size(args.size)
    res: dict = {"benchmark": "batch", "size": f"{w}x{h}", "cores": len(os.sched_getaffinity(0))}
    prefix, env, desc = bench_process.surfcli_command(None)
    if prefix is None:
        common.skip_ours(desc)
        res["ours_skipped"] = desc
        common.write_json(args.json, res)
        return res
    print(f"surfcli: {desc}")
    with tempfile.TemporaryDirectory(prefix="surfcli-bench-batch-") as tmp:
        tmp = Path(tmp)
        src = tmp / "in"
        src.mkdir()
        files = make_files(args.meshes, src)
        res["files"] = len(files)
        print(f"{len(files)} mesh files in {src} ({', '.join(p.name for p in files[:4])}, ...); "
              f"{res['cores']} cores; {w}x{h}")
        size = ["--size", f"{w}x{h}"]

        def batch_cmd(jobs):
            return prefix + ["batch", str(src), "-o", str(tmp / f"batch{jobs}"), "--jobs", str(jobs), "--force",
                             "--quiet"] + size

        out_loop = tmp / "loop"
        out_loop.mkdir()
        script = ('for f in "$@"; do ' + shlex.join(prefix + ["render"]) + ' "$f" -o "' + str(out_loop)
                  + '/$(basename "$f").png" ' + shlex.join(size) + ' || exit 1; done')
        loop_cmd = ["sh", "-c", script, "sh"] + [str(p) for p in files]
        sides = {"batch --jobs 2": batch_cmd(2), "render loop": loop_cmd, "batch --jobs 1": batch_cmd(1)}
        for name, cmd in sides.items():                      # warm-up: file caches, kernels
            r = peers.run_once(cmd, env=env)
            if r.returncode != 0:
                raise SystemExit(f"{name} failed: {r.stderr.strip()[-400:]}")
        n_out = len(list((tmp / "batch2").glob("*.png")))
        if n_out != len(files) or len(list(out_loop.glob("*.png"))) != len(files):
            raise SystemExit(f"expected {len(files)} images, batch wrote {n_out}")
        names = list(sides)
        times = {n: [] for n in names}
        for rep in range(max(1, args.repeats)):
            k = rep % len(names)
            for name in names[k:] + names[:k]:
                r = peers.run_once(sides[name], env=env)
                if r.returncode != 0:
                    raise SystemExit(f"{name} failed: {r.stderr.strip()[-400:]}")
                times[name].append(r.seconds)
        med = {n: statistics.median(t) for n, t in times.items()}
        print(f"\n== {len(files)} files, whole process, {args.repeats} alternating runs each (median) ==")
        for name in names:
            print(f"  {name:<16} {med[name]:8.2f} s   ({len(files) / med[name]:5.1f} files/s)")
        ratio = med["batch --jobs 2"] / med["render loop"]
        jobs_ratio = med["batch --jobs 2"] / med["batch --jobs 1"]
        print(f"  batch --jobs 2 / render loop   {ratio:.2f}x   (target: at most 0.50x)")
        print(f"  batch --jobs 2 / --jobs 1      {jobs_ratio:.2f}x")
        res.update(seconds=med, runs=times, batch_vs_loop=ratio, jobs2_vs_jobs1=jobs_ratio)
    common.write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
