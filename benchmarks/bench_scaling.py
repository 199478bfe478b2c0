"""Does the raster stage grow linearly with triangles and with pixels?

    python benchmarks/bench_scaling.py [--repeats 5] [--threads N]

Triangles: the shared bunny subdivided 0..3 times (16k .. 1M triangles), drawn
at 1920x1080 with the same framing; pixels: the bunny subdivided twice (261k
triangles) drawn at 480x270 .. 3840x2160 (aa=1).  For each series the script
prints the median raster time, the average time per triangle (or per million
pixels), and the marginal cost from the previous row (extra time / extra
triangles or pixels).  Linear growth shows as a marginal cost that stays
roughly constant while the average falls toward it (fixed per-frame work is
amortised).  There is no peer here: the question is about surfcli's own
growth.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402


def median_raster(surfcli, mesh, size, repeats, threads):
    frame = surfcli.render_mesh(mesh, size=size, aa=1, threads=threads)     # warm-up, framing
    camera = frame.camera
    times = []
    for _ in range(repeats):
        f = surfcli.render_mesh(mesh, camera=camera, aa=1, threads=threads)
        times.append(f.timings["raster"])
    return statistics.median(times), f.stats


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--mesh", type=Path, default=common.DEFAULT_MESH)
    args = ap.parse_args(argv)
    surfcli, why = common.import_ours("mesh")
    if surfcli is None:
        common.skip_ours(why)
        return 0
    from surfcli.camera import Camera
    from surfcli.mesh import Mesh

    print("== triangles: bunny subdivided 0..3 times, 1920x1080 ==")
    prev = None
    for level in range(4):
        v, f = common.load_mesh(args.mesh, level)
        mesh = Mesh(v, f)
        t, stats = median_raster(surfcli, mesh, (1920, 1080), args.repeats, args.threads)
        per = t / len(f) * 1e9
        marginal = "" if prev is None else f"  marginal {(t - prev[0]) / (len(f) - prev[1]) * 1e9:6.1f} ns/triangle"
        prev = (t, len(f))
        print(f"  {len(f):>9,} triangles  raster {t * 1e3:8.1f} ms  average {per:7.1f} ns/triangle{marginal}",
              flush=True)

    print("== pixels: bunny subdivided twice, 480x270 .. 3840x2160 ==")
    v, f = common.load_mesh(args.mesh, 2)
    mesh = Mesh(v, f)
    ref = surfcli.render_mesh(mesh, size=(480, 270), aa=1).camera
    prev = None
    for w, h in ((480, 270), (960, 540), (1920, 1080), (3840, 2160)):
        camera = Camera(w, h, ref.view, ref.projection)      # the same view, more pixels
        times = []
        for _ in range(args.repeats):
            fr = surfcli.render_mesh(mesh, camera=camera, aa=1, threads=args.threads)
            times.append(fr.timings["raster"])
        t = statistics.median(times)
        covered = int(fr.stats["fragments"])
        per = t / (w * h) * 1e6 * 1e3
        marginal = "" if prev is None else f"  marginal {(t - prev[0]) / (w * h - prev[1]) * 1e9:6.2f} ms/Mpix"
        prev = (t, w * h)
        print(f"  {w:>4}x{h:<4} {w * h / 1e6:6.2f} Mpix ({covered / 1e6:5.2f} M fragments)  raster "
              f"{t * 1e3:8.1f} ms  average {per:7.2f} ms/Mpix{marginal}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
