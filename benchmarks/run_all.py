"""Run the peer self-check and the benchmarks, then print one Markdown summary.

    python benchmarks/run_all.py [--threads N] [--mesh PATH] [--texture-mesh fuze|capsule|PATH]
                                 [--no-matplotlib-1000] [--peer-only] [--full]

The benchmarks: bench_raster, bench_phong, bench_texture, bench_fill,
bench_blend, bench_shadows, bench_axes, bench_batch, bench_dask, bench_turntable and bench_process.

Each benchmark runs in its own process (so one's memory or JIT state does not
affect the next) with modest repeats (``--full``: the scripts' defaults), and
writes JSON that this script turns into the table.  The table and the machine
lines are meant to be pasted into the README verbatim: quote figures only from
such a run, with its machine lines.
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
import peers   # noqa: E402

HERE = Path(__file__).resolve().parent


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--mesh", type=Path, default=common.DEFAULT_MESH)
    ap.add_argument("--texture-mesh", default="fuze", help="bench_texture --mesh: fuze, capsule or a path")
    ap.add_argument("--no-matplotlib-1000", action="store_true")
    ap.add_argument("--peer-only", action="store_true", help="skip surfcli in every benchmark")
    ap.add_argument("--kernel", action="store_true",
                    help="bench_raster --kernel: time surfcli.raster.rasterize instead of render_mesh")
    ap.add_argument("--full", action="store_true", help="the scripts' default repeats instead of modest ones")
    return ap.parse_args(argv)


def run_bench(script: str, extra: list[str], tmp: Path) -> dict:
    out = tmp / f"{Path(script).stem}.json"
    cmd = [sys.executable, str(HERE / script), "--json", str(out)] + extra
    print(f"\n$ {' '.join(cmd[1:])}", flush=True)
    r = subprocess.run(cmd)
    if r.returncode != 0 or not out.exists():
        print(f"[warn] {script} exited {r.returncode}")
        return {"failed": f"exit {r.returncode}"}
    return json.loads(out.read_text())


def fmt(x, spec=".2f", unit=""):
    return "n/a" if x is None else f"{format(x, spec)}{unit}"


def ratio(x):
    return "n/a" if x is None else f"{x:.2f}×"


def _last_line(text) -> str:
    lines = [ln.strip() for ln in str(text).strip().splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def phong_rows(phong: dict) -> list[str]:
    """Table rows of bench_phong: the raster stage and the whole call against llvmpipe's GLSL shader."""
    if not phong:
        return []
    ntri = phong.get("triangles")
    size = phong.get("size", "1920x1080").replace("x", "×")
    what = (f"Phong + Blinn-Phong specular (KS {phong.get('specular', 0.3):g}, P {phong.get('shininess', 40):g}): "
            f"bunny subdivided 3× ({ntri:,} triangles), {size}" if ntri else "Phong")
    if phong.get("camera") == "own":
        what += " (the benchmark's own camera)"
    peer = "llvmpipe, same model in GLSL"
    pfig = fmt(phong.get("peer_mtri_s"), ".2f", " Mtri/s")
    rows = []
    for stage, key, rk in (("raster stage (fill + per-sample shading)", "ours_raster_mtri_s", "ratio_raster"),
                           ("whole `render_mesh` call", "ours_call_mtri_s", "ratio_call")):
        rows.append(f"| {what} — {stage} | {fmt(phong.get(key), '.2f', ' Mtri/s')} "
                    f"| {peer} | {pfig} | {ratio(phong.get(rk))} | |")
    return rows


def texture_rows(texture: dict) -> list[str]:
    """Table rows of bench_texture: per shade mode, the raster stage and the whole render_file call."""
    rows = []
    size = texture.get("size", "1920x1080").replace("x", "×")
    ntri = texture.get("triangles")
    mesh = f"`{texture.get('mesh', '?')}`" + (f" ({ntri:,} triangles" if ntri else "") + \
        (f", {texture['texture_size'].replace('x', '×')} texture)" if texture.get("texture_size") else
         (")" if ntri else ""))
    for shade, r in (texture.get("shades") or {}).items():
        what = f"Texture: {mesh}, {size}, {texture.get('filter', 'trilinear')}, shade {shade}"
        if texture.get("camera") == "own":
            what += " (the benchmark's own camera)"
        pfig = fmt(None if r.get("peer_s") is None else r["peer_s"] * 1e3, ".1f", " ms")
        for stage, key, rk in (("raster stage", "ours_raster_s", "ratio_raster"),
                               ("whole `render_file` call (with loading)", "ours_call_s", "ratio_call")):
            ours = r.get(key)
            rows.append(f"| {what} — {stage} | {fmt(None if ours is None else ours * 1e3, '.1f', ' ms')} "
                        f"| llvmpipe | {pfig} | {ratio(r.get(rk))} | |")
    return rows


def shadow_rows(shadows: dict) -> list[str]:
    """The table row of bench_shadows: the render with --shadows against the same render without."""
    if not shadows or "ratio" not in shadows:
        return []
    ntri = shadows.get("triangles")
    size = shadows.get("size", "1920x1080").replace("x", "×")
    what = (f"Shadows: bunny subdivided 3× ({ntri:,} triangles) + `--floor`, {size}, one directional light, "
            f"{shadows.get('shade', 'gouraud')}, aa {shadows.get('aa', 3)} — whole `render_mesh` call")
    return [f"| {what} | {fmt(shadows['shadows_s'] * 1e3, '.0f', ' ms')} | surfcli without `--shadows` "
            f"| {fmt(shadows['none_s'] * 1e3, '.0f', ' ms')} | {ratio(shadows['none_s'] / shadows['shadows_s'])} | |"]


def axes_rows(axes: dict) -> list[str]:
    """The table rows of bench_axes: a plot with axes, colour bar and title against --axes none."""
    rows = []
    for key, what in (("process", "whole process"), ("call", "`surfcli.plot` call in one process")):
        r = (axes or {}).get(key)
        if not r:
            continue
        rows.append(f"| Axes: `surfcli plot \"sin(x)*cos(y)\" --colormap viridis --title …`, 800×600, axes + colour bar "
                    f"+ title — {what} (added: {r['added_ms']:+.1f} ms) | {fmt(r['with_s'] * 1e3, '.0f', ' ms')} "
                    f"| surfcli `--axes none --no-colorbar` | {fmt(r['without_s'] * 1e3, '.0f', ' ms')} "
                    f"| {ratio(r['ratio'])} | |")
    return rows


def batch_rows(batch: dict, turntable: dict, dask: dict | None = None) -> list[str]:
    """The table rows of bench_batch (a batch against a shell loop of renders, --jobs 1 against 2) and
    bench_turntable (one --turntable process against one process per frame)."""
    rows = []
    sec = (batch or {}).get("seconds") or {}
    if "batch --jobs 2" in sec and "render loop" in sec:
        what = f"Batch: {batch.get('files', 24)} mesh files (the shared meshes + subdivided copies), {batch.get('size', '800x600').replace('x', '×')}"
        rows.append(f"| {what} — `surfcli batch --jobs 2` (whole process) | {sec['batch --jobs 2']:.2f} s "
                    f"| a shell loop of `surfcli render` | {sec['render loop']:.2f} s "
                    f"| {ratio(sec['render loop'] / sec['batch --jobs 2'])} | |")
        if "batch --jobs 1" in sec:
            rows.append(f"| {what} — `--jobs 2` against `--jobs 1` | {sec['batch --jobs 2']:.2f} s "
                        f"| surfcli `batch --jobs 1` | {sec['batch --jobs 1']:.2f} s "
                        f"| {ratio(sec['batch --jobs 1'] / sec['batch --jobs 2'])} | |")
    d = (dask or {}).get("seconds") or {}
    names = sorted(d)
    if len(names) == 2:
        ours = next(n for n in names if "scheduler" in n or "dask" in n.lower())
        peer = next(n for n in names if n != ours)
        rows.append(f"| Batch on a Dask LocalCluster of 2 worker processes — `surfcli batch --scheduler` "
                    f"| {d[ours]:.2f} s | surfcli `{peer}` | {d[peer]:.2f} s | {ratio(d[peer] / d[ours])} | |")
    t = turntable or {}
    if "turntable_s" in t:
        n = t.get("frames", 36)
        rows.append(f"| Turntable: {n} frames of the bunny at 800×600 — one `surfcli render --turntable {n}` process "
                    f"| {t['turntable_s']:.2f} s | {n} `surfcli render --azimuth …` processes "
                    f"| {t['processes_s']:.2f} s | {ratio(t['processes_s'] / t['turntable_s'])} | |")
    return rows


def summary(raster: dict, fill: dict, proc: dict, info: dict, threads, phong: dict | None = None,
            texture: dict | None = None, blend: dict | None = None, shadows: dict | None = None,
            axes: dict | None = None, batch: dict | None = None, turntable: dict | None = None,
            dask: dict | None = None) -> str:
    lines = ["| Benchmark | surfcli | Peer | Peer figure | Speed ratio (surfcli ÷ peer) | Memory ratio (surfcli ÷ peer) |",
             "|---|---|---|---|---|---|"]
    ntri = raster.get("triangles")
    size = raster.get("size", "1920x1080").replace("x", "×")
    what = f"Raster: bunny subdivided 3× ({ntri:,} triangles), {size}, Gouraud" if ntri else "Raster"
    if raster.get("camera") == "own":
        what += " (the benchmark's own camera)"
    kernel = raster.get("mode") == "kernel"
    stage = "`rasterize()` kernel on clip coordinates" if kernel else "raster stage"
    lines.append(f"| {what} — {stage} | {fmt(raster.get('ours_raster_mtri_s'), '.2f', ' Mtri/s')} "
                 f"| llvmpipe | {fmt(raster.get('peer_mtri_s'), '.2f', ' Mtri/s')} "
                 f"| {ratio(raster.get('ratio_raster'))} | |")
    if not kernel:
        lines.append(f"| {what} — whole `render_mesh` call | {fmt(raster.get('ours_call_mtri_s'), '.2f', ' Mtri/s')} "
                     f"| llvmpipe | {fmt(raster.get('peer_mtri_s'), '.2f', ' Mtri/s')} "
                     f"| {ratio(raster.get('ratio_call'))} | |")
    lines += phong_rows(phong or {})
    lines += texture_rows(texture or {})
    lines += shadow_rows(shadows or {})
    lines += axes_rows(axes or {})
    lines += batch_rows(batch or {}, turntable or {}, dask or {})
    if fill:
        fsize = fill.get("size", "1920x1080").replace("x", "×")
        case = "back to front, every layer passes (worst case)" if fill.get("order") == "back_to_front" \
            else "front to back (best case)"
        lines.append(f"| Fill: {fill.get('layers', 64)} full-screen depth-tested Gouraud layers, {fsize}, {case} "
                     f"| {fmt(fill.get('ours_mpix_s'), '.0f', ' Mpix/s')} | llvmpipe "
                     f"| {fmt(fill.get('peer_mpix_s'), '.0f', ' Mpix/s')} | {ratio(fill.get('ratio'))} | |")
    if blend:
        bsize = blend.get("size", "1920x1080").replace("x", "×")
        lines.append(f"| Transparency: {blend.get('layers', 64)} full-screen layers at opacity "
                     f"{blend.get('opacity', 0.5):g}, {bsize}, exact (any order) vs llvmpipe's blending pre-sorted "
                     f"back to front | {fmt(None if blend.get('ours_s') is None else blend['ours_s'] * 1e3, '.0f', ' ms')} "
                     f"| llvmpipe | {fmt(None if blend.get('peer_s') is None else blend['peer_s'] * 1e3, '.0f', ' ms')} "
                     f"| {ratio(blend.get('ratio'))} | |")
    for n, rows in (proc.get("grids") or {}).items():
        ours = rows.get("surfcli", {})
        for peer in ("gnuplot", "matplotlib"):
            p = rows.get(peer)
            if not p:
                continue
            if "skipped" in p:
                pfig = f"skipped ({_last_line(p['skipped'])[:80]})"
            else:
                pfig = f"{p['seconds']:.2f} s, {p['peak_mb']:.0f} MB"
            ofig = f"{ours['seconds']:.2f} s, {ours['peak_mb']:.0f} MB" if "seconds" in ours else "n/a"
            sp = mem = None
            if "seconds" in ours and "seconds" in p:
                sp = p["seconds"] / ours["seconds"]
                mem = ours["peak_mb"] / p["peak_mb"]
            lines.append(f"| Process: `surfcli plot \"sin(x)*cos(y)\" --grid {n}x{n} --size 800x600` "
                         f"(wall time, peak RSS) | {ofig} | {peer} | {pfig} | {ratio(sp)} | {ratio(mem)} |")
    notes = [
        "",
        "Speed ratio > 1: surfcli is faster; memory ratio < 1: surfcli uses less. "
        "Medians of alternating runs in one session; MB = 10^6 bytes of peak RSS.",
        "",
        f"Machine: {info['cpu']}, {info['cores']} cores (shared); Python {info['python']}, "
        f"numba {info['numba']}; threads: {threads or 'all cores'}.  ",
        f"Peer: {info['llvmpipe']}.  ",
        f"{proc.get('gnuplot', info['gnuplot'])}; matplotlib {proc.get('matplotlib', 'n/a')}.  ",
        f"surfcli {info.get('surfcli', 'n/a')}, commit {info.get('commit', 'n/a')}, run {info['date']}.",
    ]
    skipped = [f"{d.get('benchmark', '?')} {k[:-len('_skipped')]}: {_last_line(v)}"
               for d in (raster, phong or {}, texture or {}, shadows or {}, axes or {}, batch or {},
                         turntable or {}, dask or {}, fill, blend or {}, proc)
               for k, v in d.items() if k.endswith("_skipped")]
    if skipped:
        notes += ["", "Skipped: " + "; ".join(dict.fromkeys(skipped)) + "."]
    return "\n".join(lines + notes)


def main(argv=None) -> int:
    args = parse_args(argv)
    common_opts = (["--threads", str(args.threads)] if args.threads else []) + \
                  (["--peer-only"] if args.peer_only else [])
    print("$ python benchmarks/check_peers.py", flush=True)
    subprocess.run([sys.executable, str(HERE / "check_peers.py")])

    with tempfile.TemporaryDirectory(prefix="surfcli-runall-") as tmpname:
        tmp = Path(tmpname)
        modest = [] if args.full else ["--repeats", "5"]
        raster = run_bench("bench_raster.py", modest + common_opts + ["--mesh", str(args.mesh)]
                           + (["--kernel"] if args.kernel else []), tmp)
        phong = run_bench("bench_phong.py", modest + common_opts + ["--mesh", str(args.mesh)], tmp)
        texture = run_bench("bench_texture.py", modest + common_opts + ["--mesh", str(args.texture_mesh)], tmp)
        fill = run_bench("bench_fill.py", modest + common_opts, tmp)
        blend = run_bench("bench_blend.py", modest + common_opts, tmp)
        shadows = run_bench("bench_shadows.py", modest + common_opts + ["--mesh", str(args.mesh)], tmp)
        axes = run_bench("bench_axes.py", [] if args.full else ["--repeats", "7"], tmp)
        batch = run_bench("bench_batch.py", [] if args.full else ["--repeats", "1"], tmp)
        turntable = run_bench("bench_turntable.py", [] if args.full else ["--repeats", "1"], tmp)
        dask = run_bench("bench_dask.py", [] if args.full else ["--repeats", "1"], tmp)
        pmodest = [] if args.full else ["--repeats", "3", "--repeats-1000", "2"]
        popts = pmodest + (["--no-matplotlib-1000"] if args.no_matplotlib_1000 else []) + \
            (["--peer-only"] if args.peer_only else [])
        proc = run_bench("bench_process.py", popts, tmp)

    info = peers.machine_info()
    info["date"] = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
    try:
        info["commit"] = subprocess.run(["git", "-C", str(common.REPO), "rev-parse", "--short", "HEAD"],
                                        capture_output=True, text=True).stdout.strip() or "n/a"
    except OSError:
        pass
    mod, _ = common.import_ours()
    if mod is not None:
        info["surfcli"] = getattr(mod, "__version__", "?")
    print("\n\n## Summary (Markdown)\n")
    print(summary(raster, fill, proc, info, args.threads, phong=phong, texture=texture, blend=blend,
                  shadows=shadows, axes=axes, batch=batch, turntable=turntable, dask=dask))
    return 0


if __name__ == "__main__":
    sys.exit(main())
