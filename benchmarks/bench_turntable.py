"""A turntable in one process against one process per frame.

    python benchmarks/bench_turntable.py [--repeats 3] [--frames 36] [--mesh bunny.ply] [--json FILE]

Both sides render the bunny (/work/shared/meshes/bunny.ply) at 800x600 from ``--frames`` azimuths:

* turntable: one ``surfcli render bunny.ply --turntable 36 -o frames/{index:04d}.png`` process
  (the mesh loaded and prepared once, the camera moved per frame);
* processes: 36 ``surfcli render bunny.ply --azimuth A -o frame.png`` processes, A = -60 + 10 i.

Whole processes (spawn to exit), the sides alternating, median of the repeats.  Printed: both
times, the time per frame and the ratio (turntable / processes; the issue's target: at most 0.3x).
Not part of run_all.py.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_process  # noqa: E402
import common  # noqa: E402
import peers   # noqa: E402

BUNNY = str(common.DEFAULT_MESH)
AZIMUTH = -60.0


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per side")
    ap.add_argument("--frames", type=int, default=36)
    ap.add_argument("--mesh", default=BUNNY)
    ap.add_argument("--json", default=None)
    return ap.parse_args(argv)


def main(argv=None) -> dict:
    args = parse_args(argv)
    res: dict = {"benchmark": "turntable", "size": "800x600", "frames": args.frames, "mesh": args.mesh}
    prefix, env, desc = bench_process.surfcli_command(None)
    if prefix is None:
        common.skip_ours(desc)
        res["ours_skipped"] = desc
        common.write_json(args.json, res)
        return res
    if not Path(args.mesh).exists():
        raise SystemExit(f"{args.mesh}: no such mesh")
    print(f"surfcli: {desc}")
    n = args.frames
    with tempfile.TemporaryDirectory(prefix="surfcli-bench-turntable-") as tmp:
        frames_dir = Path(tmp) / "frames"
        frames_dir.mkdir()
        base = prefix + ["render", args.mesh, "--size", "800x600"]

        def turntable():
            r = peers.run_once(base + ["--turntable", str(n), "-o", str(frames_dir / "{index:04d}.png")], env=env)
            if r.returncode != 0:
                raise SystemExit(f"surfcli --turntable failed: {r.stderr.strip()[-400:]}")
            return r.seconds

        def processes():
            total = 0.0
            for i in range(n):
                az = AZIMUTH + 360.0 * i / n
                r = peers.run_once(base + ["--azimuth", repr(az), "-o", str(Path(tmp) / f"single{i:04d}.png")],
                                   env=env)
                if r.returncode != 0:
                    raise SystemExit(f"surfcli render failed: {r.stderr.strip()[-400:]}")
                total += r.seconds
            return total

        peers.run_once(base + ["-o", str(Path(tmp) / "warm.png")], env=env)        # warm-up: caches, kernels
        times = {"turntable": [], "processes": []}
        for rep in range(args.repeats):
            for side in (("turntable", "processes") if rep % 2 == 0 else ("processes", "turntable")):
                times[side].append(turntable() if side == "turntable" else processes())
        written = len(list(frames_dir.glob("*.png")))
        if written != n:
            raise SystemExit(f"the turntable wrote {written} frames, not {n}")
    t, p = (statistics.median(times[s]) for s in ("turntable", "processes"))
    print(f"\n== {n} frames of {Path(args.mesh).name} at 800x600, whole processes, {args.repeats} alternating "
          "runs each (median) ==")
    print(f"  one --turntable {n} process      {t:8.2f} s   {t / n * 1e3:7.1f} ms/frame")
    print(f"  {n} separate --azimuth processes {p:8.2f} s   {p / n * 1e3:7.1f} ms/frame")
    print(f"  ratio turntable / processes     {t / p:8.2f}x   (target: at most 0.3x)")
    res.update({"turntable_s": t, "processes_s": p, "ratio": t / p,
                "turntable_runs": times["turntable"], "processes_runs": times["processes"]})
    common.write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
