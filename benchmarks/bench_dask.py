"""surfcli batch on a Dask cluster against the same batch with --jobs 2, side by side.

    python benchmarks/bench_dask.py [--repeats 3] [--size 800x600] [--json FILE]

The files: bench_batch.py's 24 (the shared meshes and subdivided copies,
written to a temporary folder at run time).  The cluster: a LocalCluster of 2
worker processes with 1 thread each, started once (its workers warmed by the
warm-up run).  Sides, alternating, order rotated every repeat, timed around
the ``surfcli.batch(...)`` call with ``force=True`` (every repeat renders
every file):

* jobs 2: ``surfcli.batch(DIR, OUT, jobs=2)`` (a process pool started by the call);
* dask: ``surfcli.batch(DIR, OUT, scheduler=ADDRESS)`` (the bytes sent, the images returned).

Printed: the median times and dask / jobs 2 (target: at most 1.5x).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_batch  # noqa: E402
import common  # noqa: E402


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per side")
    ap.add_argument("--size", default="800x600")
    ap.add_argument("--meshes", type=Path, default=bench_batch.MESHES)
    ap.add_argument("--json", default=None)
    return ap.parse_args(argv)


def main(argv=None) -> dict:
    args = parse_args(argv)
    w, h = common.parse_size(args.size)
    res: dict = {"benchmark": "dask", "size": f"{w}x{h}", "cores": len(os.sched_getaffinity(0))}
    try:
        import distributed
    except ImportError:
        print('dask is not installed (pip install "surfcli[dask]"): skipped')
        res["skipped"] = "dask missing"
        common.write_json(args.json, res)
        return res
    common.use_repo_surfcli()
    import surfcli
    root = str(Path(surfcli.__file__).resolve().parents[1])
    os.environ["PYTHONPATH"] = root + (os.pathsep + os.environ["PYTHONPATH"] if os.environ.get("PYTHONPATH") else "")
    with tempfile.TemporaryDirectory(prefix="surfcli-bench-dask-") as tmp, \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address=None, silence_logs=40) as lc:
        tmp = Path(tmp)
        src = tmp / "in"
        src.mkdir()
        files = bench_batch.make_files(args.meshes, src)
        res["files"] = len(files)
        print(f"{len(files)} mesh files in {src}; {res['cores']} cores; {w}x{h}; "
              f"cluster {lc.scheduler_address} (2 processes x 1 thread)")
        sides = {"batch --jobs 2": dict(jobs=2), "batch --scheduler": dict(scheduler=lc.scheduler_address)}

        def once(name):
            t = time.perf_counter()
            rows = surfcli.batch(src, tmp / name.split()[-1].lstrip("-"), force=True, size=(w, h),
                                 **sides[name])
            dt = time.perf_counter() - t
            bad = [r for r in rows if r["status"] != "rendered"]
            if bad:
                raise SystemExit(f"{name}: {bad[0]['input']}: {bad[0]['status']} {bad[0]['error']}")
            return dt

        for name in sides:                    # warm-up: file caches, the workers' kernels
            once(name)
        names = list(sides)
        same = all((tmp / "2" / f"{Path(f).stem}.png").read_bytes() == (tmp / "scheduler" / f"{Path(f).stem}.png")
                   .read_bytes() for f in files)
        times = {n: [] for n in names}
        for rep in range(max(1, args.repeats)):
            k = rep % len(names)
            for name in names[k:] + names[:k]:
                times[name].append(once(name))
        med = {n: statistics.median(t) for n, t in times.items()}
        print(f"\n== {len(files)} files, {args.repeats} alternating runs each (median) ==")
        for name in names:
            print(f"  {name:<18} {med[name]:8.2f} s   ({len(files) / med[name]:5.1f} files/s)")
        ratio = med["batch --scheduler"] / med["batch --jobs 2"]
        print(f"  --scheduler / --jobs 2   {ratio:.2f}x   (target: at most 1.50x)")
        print(f"  images identical: {same}")
        res.update(seconds=med, runs=times, dask_vs_jobs2=ratio, identical=same)
    common.write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
