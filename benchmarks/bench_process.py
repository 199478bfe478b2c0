"""Whole-process cost of one function plot: surfcli vs gnuplot vs matplotlib.

    python benchmarks/bench_process.py [--repeats 5] [--repeats-1000 3] [--grids 200,1000]
                                       [--no-matplotlib-1000] [--gnuplot-depthorder] [--out DIR]

The plot: sin(x)*cos(y) over [-5,5]^2 on an N x N grid into an 800x600 PNG.

* ours: ``surfcli plot "sin(x)*cos(y)" --grid NxN --size 800x600 -o FILE``
  (default anti-aliasing on), with a warm JIT cache: one untimed run first.
* gnuplot: pngcairo 800x600, ``set pm3d``, ``set isosamples N,N``,
  ``set samples N,N``, ``splot [-5:5][-5:5] sin(x)*cos(y) with pm3d``.
  pm3d has no z-buffer: its hidden-surface method is the order in which it
  draws the quadrangles.  Default here is gnuplot's default
  (``scansautomatic``: a scan order picked from the view); with
  ``--gnuplot-depthorder`` it sorts every quadrangle by depth first.
* matplotlib: Agg, ``plot_surface(X, Y, Z, rstride=1, cstride=1, shade=True,
  antialiased=False)``, 8x6 in at 100 dpi.

Measured per run: wall time (spawn to exit) and the child's peak RSS
(``os.wait4``; the run is started by a ~10 MB helper so the benchmark's own
memory does not leak into the figure).  Each side gets one untimed warm-up run
(file caches, matplotlib's font cache, our JIT cache), then the timed runs
alternate between the tools, order rotated every repeat.  Medians, peak RSS
(max over runs) and ratios vs gnuplot are printed.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import shlex
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
import peers   # noqa: E402

EXPR = "sin(x)*cos(y)"


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per tool at the small grid(s)")
    ap.add_argument("--repeats-1000", type=int, default=3, help="timed runs per tool at grids >= 1000")
    ap.add_argument("--grids", default="200,1000", help="comma-separated N for N x N grids")
    ap.add_argument("--no-matplotlib-1000", action="store_true",
                    help="skip matplotlib at grids >= 1000 (about 8 s and 0.8 GB each here)")
    ap.add_argument("--gnuplot-depthorder", action="store_true",
                    help="gnuplot `set pm3d depthorder` instead of its default scan order")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds before a run is killed")
    ap.add_argument("--peer-only", action="store_true", help="skip surfcli even if available")
    ap.add_argument("--surfcli", default=None,
                    help="command that runs the CLI (shell-split), default: `surfcli` on PATH, "
                         "else python -c 'from surfcli.cli import main; main()' on this working tree")
    ap.add_argument("--out", type=Path, default=None, help="keep the PNGs here (default: a temp dir)")
    ap.add_argument("--json", default=None)
    return ap.parse_args(argv)


def surfcli_command(override: str | None = None) -> tuple[list[str] | None, dict, str]:
    """(argv prefix, extra env, description) for running the surfcli CLI, or (None, {}, reason)."""
    if override:
        prefix = shlex.split(override)
        return prefix, {}, f"{override} (--surfcli)"
    exe = shutil.which("surfcli")
    if exe:
        return [exe], {}, f"{exe} (installed entry point)"
    common.use_repo_surfcli()
    try:
        spec = importlib.util.find_spec("surfcli.cli")
    except Exception as exc:        # surfcli/__init__ itself failing
        return None, {}, f"`import surfcli` failed ({type(exc).__name__}: {exc})"
    if spec is None:
        return None, {}, "surfcli.cli does not exist yet and no `surfcli` on PATH"
    env = {"PYTHONPATH": os.pathsep.join(filter(None, [str(common.REPO), os.environ.get("PYTHONPATH")]))}
    return ([sys.executable, "-c", "from surfcli.cli import main; main()"], env,
            f"{sys.executable} -c 'from surfcli.cli import main; main()' with PYTHONPATH={common.REPO}")


def ours_cmd(prefix, n, out, timings=False):
    cmd = prefix + ["plot", EXPR, "--grid", f"{n}x{n}", "--size", "800x600", "-o", str(out)]
    return cmd + (["--timings"] if timings else [])


def png_size(path) -> str:
    try:
        import imageio.v3 as iio
        img = iio.imread(path)
        return f"{img.shape[1]}x{img.shape[0]}"
    except Exception as exc:
        return f"unreadable ({type(exc).__name__})"


def main(argv=None) -> dict:
    args = parse_args(argv)
    grids = [int(g) for g in args.grids.split(",") if g.strip()]
    res: dict = {"benchmark": "process", "expr": EXPR, "size": "800x600", "grids": {}}

    tmp_ctx = None
    if args.out is None:
        tmp_ctx = tempfile.TemporaryDirectory(prefix="surfcli-bench-")
        outdir = Path(tmp_ctx.name)
    else:
        outdir = args.out
        outdir.mkdir(parents=True, exist_ok=True)

    floor = peers.rss_floor()
    res["rss_floor_mb"] = floor / 1e6
    print(f"peak-RSS floor of the measuring helper: {floor / 1e6:.1f} MB "
          "(figures below it cannot be measured)")

    # --- which tools ------------------------------------------------------
    tools: dict[str, dict] = {}
    if args.peer_only:
        common.skip_ours("--peer-only")
        res["ours_skipped"] = "--peer-only"
    else:
        prefix, env, desc = surfcli_command(args.surfcli)
        if prefix is None:
            common.skip_ours(desc)
            res["ours_skipped"] = desc
        else:
            print(f"surfcli: {desc}")
            tools["surfcli"] = {"prefix": prefix, "env": env}
    try:
        term, note = peers.gnuplot_terminal()
        tools["gnuplot"] = {"note": note}
        order = "depthorder" if args.gnuplot_depthorder else "scansautomatic (default)"
        print(f"gnuplot: {peers.gnuplot_version()}, terminal {term}, pm3d {order}"
              + (f"  NOTE: {note}" if note else ""))
        res["gnuplot"] = f"{peers.gnuplot_version()}; {term}; pm3d {order}"
    except peers.PeerMissing as exc:
        print(f"[skip] gnuplot: {exc}")
        res["gnuplot_skipped"] = str(exc)
    if peers.matplotlib_available():
        import matplotlib
        tools["matplotlib"] = {}
        print(f"matplotlib: {matplotlib.__version__} (Agg) in {sys.executable}")
        res["matplotlib"] = matplotlib.__version__
    else:
        print("[skip] matplotlib: not installed (pip install .[bench])")
        res["matplotlib_skipped"] = "not installed"

    def command(tool, n, timings=False):
        out = outdir / f"{tool}_{n}.png"
        if tool == "surfcli":
            return ours_cmd(tools[tool]["prefix"], n, out, timings), tools[tool]["env"], out
        if tool == "gnuplot":
            return peers.gnuplot_cmd(n, str(out), depthorder=args.gnuplot_depthorder)[0], None, out
        return peers.matplotlib_cmd(n, str(out)), None, out

    # --- warm-up: one untimed run per tool at the smallest grid ------------
    n0 = min(grids)
    for tool in list(tools):
        cmd, env, out = command(tool, n0, timings=(tool == "surfcli"))
        try:
            r = peers.run_once(cmd, env=env, timeout=args.timeout)
        except (TimeoutError, RuntimeError) as exc:
            r = None
            err = str(exc)
        if r is None or r.returncode != 0:
            if r is not None:
                tail = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
                err = f"exit {r.returncode}: {tail[-1].strip() if tail else 'no message'}"
            print(f"[skip] {tool}: warm-up run failed: {err}")
            print(f"       command: {' '.join(cmd)}")
            res[f"{tool}_skipped"] = f"warm-up failed: {err}"
            del tools[tool]
            continue
        print(f"warm-up {tool} {n0}x{n0}: {r.seconds:.2f} s, {r.peak_rss_bytes / 1e6:.0f} MB")
        if tool == "surfcli":
            for line in r.stderr.strip().splitlines():
                print(f"    {line}")
    if not tools:
        print("nothing to run")
        return res

    # --- timed runs ---------------------------------------------------------
    for n in grids:
        big = n >= 1000
        reps = args.repeats_1000 if big else args.repeats
        names = [t for t in tools if not (t == "matplotlib" and big and args.no_matplotlib_1000)]
        if big and args.no_matplotlib_1000 and "matplotlib" in tools:
            print(f"[skip] matplotlib {n}x{n}: --no-matplotlib-1000")
        print(f"\n== {EXPR} on {n}x{n} grid, 800x600 PNG, {reps} timed runs each ==", flush=True)
        times = {t: [] for t in names}
        peaks = {t: [] for t in names}
        failed: dict[str, str] = {}
        for rep in range(max(1, reps)):
            k = rep % len(names)
            order = names[k:] + names[:k]
            for tool in order:
                if tool in failed:
                    continue
                cmd, env, out = command(tool, n)
                try:
                    r = peers.run_once(cmd, env=env, timeout=args.timeout)
                    if r.returncode != 0:
                        raise RuntimeError(f"exit {r.returncode}: {r.stderr.strip()[-600:]}")
                except (TimeoutError, RuntimeError) as exc:
                    failed[tool] = str(exc)
                    print(f"  [skip] {tool}: {exc}")
                    continue
                times[tool].append(r.seconds)
                peaks[tool].append(r.peak_rss_bytes)
                print(f"  run {rep + 1} {tool:<10} {r.seconds:7.3f} s  {r.peak_rss_bytes / 1e6:7.0f} MB", flush=True)

        rows = {}
        for tool in names:
            if times[tool]:
                rows[tool] = {"seconds": peers.median(times[tool]), "peak_mb": max(peaks[tool]) / 1e6,
                              "runs": len(times[tool]), "png": png_size(outdir / f"{tool}_{n}.png")}
            elif tool in failed:
                rows[tool] = {"skipped": failed[tool]}
        g = rows.get("gnuplot", {})
        print(f"\n  {'tool':<11}{'median s':>10}{'peak MB':>10}{'speed vs gnuplot':>18}{'memory vs gnuplot':>19}  image")
        for tool, row in rows.items():
            if "skipped" in row:
                print(f"  {tool:<11}  skipped: {row['skipped']}")
                continue
            if "seconds" in g:
                row["speed_vs_gnuplot"] = g["seconds"] / row["seconds"]
                row["memory_vs_gnuplot"] = row["peak_mb"] / g["peak_mb"]
            sp = common.fmt_ratio(row.get("speed_vs_gnuplot"))
            mem = common.fmt_ratio(row.get("memory_vs_gnuplot"))
            print(f"  {tool:<11}{row['seconds']:10.3f}{row['peak_mb']:10.0f}{sp:>18}{mem:>19}  {row['png']}")
        print("  (speed vs gnuplot > 1: faster than gnuplot; memory vs gnuplot < 1: less memory)")
        if "surfcli" in rows and "seconds" in rows["surfcli"]:
            cmd, env, out = command("surfcli", n, timings=True)
            try:
                r = peers.run_once(cmd, env=env, timeout=args.timeout)
                rows["surfcli"]["timings"] = r.stderr.strip()
                print("  surfcli --timings of one extra (untimed) run:")
                for line in r.stderr.strip().splitlines():
                    print(f"    {line}")
            except (TimeoutError, RuntimeError) as exc:
                print(f"  (surfcli --timings run failed: {exc})")
        res["grids"][str(n)] = rows

    if tmp_ctx is not None:
        tmp_ctx.cleanup()
    else:
        print(f"\nimages kept in {outdir}")
    common.write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
