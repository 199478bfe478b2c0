"""Shadows: the 1M-triangle bunny on a floor, one directional light, with and without --shadows.

    python benchmarks/bench_shadows.py [--repeats 7] [--threads N] [--size 1920x1080]
                                       [--subdivide 3] [--mesh PATH] [--shade gouraud] [--aa 3]

The shared Stanford bunny subdivided three times with trimesh (1,043,264
triangles), turned Z-up (the file is Y-up), with ``floor=True`` (a ground plane under it), drawn at 1920x1080
with the default shade (Gouraud) and aa, lit by one directional light
(``directional dir=-0.4,0.6,1``, camera space) and the default ambient
light.  Timed: the whole ``surfcli.render_mesh`` call, with ``shadows=True``
(the light's shadow map pass, then the main render looking it up per sample)
and without, alternating (the order flipped every repeat) in one process,
after one warm-up call of each.  Medians, the ratio (shadows / none) and the
shadow-map pass's own time (``frame.timings["shadows"]``) are printed; the
issue asks for a ratio of at most 2 (shadows costing at most 1x more).
Both images are written to benchmarks/out/.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

LIGHT = "directional dir=-0.4,0.6,1"


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--subdivide", type=int, default=3)
    ap.add_argument("--mesh", type=Path, default=common.DEFAULT_MESH)
    ap.add_argument("--shade", default="gouraud")
    ap.add_argument("--aa", type=int, default=3)
    ap.add_argument("--peer-only", action="store_true", help="no peer here: nothing to run")
    ap.add_argument("--out", type=Path, default=common.OUT_DIR, help="where the images are written")
    ap.add_argument("--json", default=None, help="also write the results here")
    return ap.parse_args(argv)


def main(argv=None) -> dict:
    args = parse_args(argv)
    W, H = common.parse_size(args.size)
    res: dict = {"benchmark": "shadows", "size": f"{W}x{H}", "repeats": args.repeats, "threads": args.threads,
                 "shade": args.shade, "aa": args.aa, "light": LIGHT}
    surfcli, why = (None, "--peer-only") if args.peer_only else common.import_ours("mesh", "render")
    if surfcli is None:
        common.skip_ours(why)
        res["ours_skipped"] = why
        common.write_json(args.json, res)
        return res
    from surfcli.mesh import Mesh
    vertices, faces = common.load_mesh(args.mesh, args.subdivide)
    # the bunny's file is Y-up: turned Z-up (as --up y does), so that the floor is under its feet
    vertices = np.ascontiguousarray(np.c_[vertices[:, 0], -vertices[:, 2], vertices[:, 1]])
    mesh = Mesh(vertices=vertices, faces=faces)
    res.update(triangles=len(faces), vertices=len(vertices))
    print(f"triangles: {len(faces):,} + the floor at {W}x{H}, {args.shade}, aa {args.aa}, one light: {LIGHT}",
          flush=True)
    options = dict(size=(W, H), shade=args.shade, aa=args.aa, threads=args.threads, lights=[LIGHT], floor=True)
    frames = {}
    for shadows in (False, True):
        t0 = time.perf_counter()
        frames[shadows] = surfcli.render_mesh(mesh, shadows=shadows, **options)
        print(f"warm-up ({'shadows' if shadows else 'no shadows'}): {time.perf_counter() - t0:.3f} s", flush=True)
    times = {False: [], True: []}
    map_times = []
    for rep in range(max(1, args.repeats)):
        order = (False, True) if rep % 2 == 0 else (True, False)
        for shadows in order:
            t0 = time.perf_counter()
            frame = surfcli.render_mesh(mesh, shadows=shadows, **options)
            times[shadows].append(time.perf_counter() - t0)
            if shadows:
                map_times.append(frame.timings.get("shadows", 0.0))
        print(f"  repeat {rep + 1}: none {times[False][-1] * 1e3:8.1f} ms   shadows {times[True][-1] * 1e3:8.1f} ms",
              flush=True)
    none, with_ = float(np.median(times[False])), float(np.median(times[True]))
    ratio = with_ / none
    res.update(none_s=none, shadows_s=with_, ratio=ratio, map_s=float(np.median(map_times)))
    print()
    print(f"median without shadows: {none * 1e3:8.1f} ms")
    print(f"median with shadows:    {with_ * 1e3:8.1f} ms   (the shadow map's pass {res['map_s'] * 1e3:.1f} ms)")
    print(f"ratio shadows / none:   {common.fmt_ratio(ratio)}   (the issue's bound: 2.00x)")
    for shadows, frame in frames.items():
        common.save_png(args.out / f"shadows_{'on' if shadows else 'off'}.png", frame.color)
    common.write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
