"""What axes, labels and a colour bar cost: an 800x600 plot with them against the same plot without.

    python benchmarks/bench_axes.py [--repeats 15] [--grid 150] [--json FILE]

Both sides are ``surfcli plot "sin(x)*cos(y)" --colormap viridis --size 800x600``:

* with: the defaults (``--axes box``, and so a colour bar), plus ``--title``;
* without: ``--axes none --no-colorbar``.

Measured two ways, the sides alternating, order rotated every repeat:

* the whole process (spawn to exit, as a user runs it), median wall time;
* in one process, the ``surfcli.plot`` call (warm), min and median.

The issue's limit: the axes add at most 30 ms.  Printed: both times, the
difference in ms and the ratio (without ÷ with: 1 = free).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_process  # noqa: E402
import common  # noqa: E402
import peers   # noqa: E402

EXPR = "sin(x)*cos(y)"
WITH = ["--colormap", "viridis", "--title", "sin(x) cos(y)"]
WITHOUT = ["--colormap", "viridis", "--axes", "none", "--no-colorbar"]


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=15, help="timed runs per side")
    ap.add_argument("--grid", type=int, default=150)
    ap.add_argument("--json", default=None)
    return ap.parse_args(argv)


def main(argv=None) -> dict:
    args = parse_args(argv)
    res: dict = {"benchmark": "axes", "size": "800x600", "grid": args.grid}
    prefix, env, desc = bench_process.surfcli_command(None)
    if prefix is None:
        common.skip_ours(desc)
        res["ours_skipped"] = desc
        common.write_json(args.json, res)
        return res
    print(f"surfcli: {desc}")
    with tempfile.TemporaryDirectory(prefix="surfcli-bench-axes-") as tmp:
        def cmd(side):
            extra = WITH if side == "with" else WITHOUT
            return prefix + ["plot", EXPR, "--grid", f"{args.grid}x{args.grid}", "--size", "800x600",
                             "-o", str(Path(tmp) / f"{side}.png")] + extra
        for side in ("with", "without"):                     # warm-up: file caches, kernels
            r = peers.run_once(cmd(side), env=env)
            if r.returncode != 0:
                raise SystemExit(f"surfcli failed: {r.stderr.strip()[-400:]}")
        times = {"with": [], "without": []}
        for rep in range(args.repeats):
            for side in (("with", "without") if rep % 2 == 0 else ("without", "with")):
                r = peers.run_once(cmd(side), env=env)
                times[side].append(r.seconds)
        w, wo = (statistics.median(times[s]) for s in ("with", "without"))
        print(f"\n== whole process, {args.repeats} alternating runs each (median) ==")
        print(f"  with axes, colour bar, title   {w * 1e3:8.1f} ms")
        print(f"  --axes none --no-colorbar      {wo * 1e3:8.1f} ms")
        print(f"  added by the axes              {(w - wo) * 1e3:8.1f} ms   ratio {wo / w:.2f}x")
        res["process"] = {"with_s": w, "without_s": wo, "added_ms": (w - wo) * 1e3, "ratio": wo / w}

    mod, _ = common.import_ours()
    if mod is None:
        common.write_json(args.json, res)
        return res
    kw = dict(grid=(args.grid, args.grid), size=(800, 600), colormap="viridis")
    sides = {"with": dict(kw, title="sin(x) cos(y)"), "without": dict(kw, axes="none", colorbar=False)}
    for s in sides.values():
        mod.plot(EXPR, **s)
    calls = {"with": [], "without": []}
    overlay = []
    for rep in range(args.repeats * 2):
        for side in (("with", "without") if rep % 2 == 0 else ("without", "with")):
            t = time.perf_counter()
            frame = mod.plot(EXPR, **sides[side])
            calls[side].append(time.perf_counter() - t)
            if side == "with":
                overlay.append(frame.timings.get("overlay", 0.0))
    w, wo = (min(calls[s]) for s in ("with", "without"))
    wm, wom = (statistics.median(calls[s]) for s in ("with", "without"))
    print(f"\n== in one process, surfcli.plot call, {args.repeats * 2} alternating calls each ==")
    print(f"  with axes, colour bar, title   min {w * 1e3:7.1f} ms   median {wm * 1e3:7.1f} ms")
    print(f"  --axes none --no-colorbar      min {wo * 1e3:7.1f} ms   median {wom * 1e3:7.1f} ms")
    print(f"  added (median)                 {(wm - wom) * 1e3:7.1f} ms   ratio {wom / wm:.2f}x"
          f"   (the overlay stage itself: median {statistics.median(overlay) * 1e3:.1f} ms)")
    res["call"] = {"with_s": wm, "without_s": wom, "added_ms": (wm - wom) * 1e3, "ratio": wom / wm,
                   "overlay_ms": statistics.median(overlay) * 1e3}
    common.write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
