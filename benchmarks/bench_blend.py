"""Transparency: 64 full-screen layers at opacity 0.5, surfcli's exact blending vs llvmpipe's sorted blending.

    python benchmarks/bench_blend.py [--layers 64] [--size 1920x1080] [--repeats 7] [--threads N]

Each layer is a full-screen quad (two triangles, w = 1) with per-vertex
colours (the layers of bench_fill.py, drawn back to front), at opacity 0.5:

* ours: ``surfcli.raster.rasterize_blended`` with an unlit vertex-colour program
  at ``--opacity 0.5``, exact whatever order the triangles come in (the layers
  are also given front to back, reported on its own line).  Here every tile's
  triangles lie in depth ranges apart, so each tile gathers them nearest first
  without fragment lists (the "layered" tiles of surfcli.kernels.blend, the same
  bits as the lists); one run through the lists alone is reported too.  One
  sample per pixel; timed: the whole call, into an RGB image;
* peer: llvmpipe drawing the same layers, pre-sorted back to front, with
  ordinary alpha blending and no depth test: the cheapest correct method for
  this one non-intersecting case; timed: clear + draw + glFinish.

Repeats alternate ours / peer in one process; the ratio is peer time / our time
(> 1: surfcli faster).  The pictures are compared at the end.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
import peers   # noqa: E402


def parse_args(argv=None):
    ap = peers.argument_parser(__doc__)
    ap.add_argument("--layers", type=int, default=64)
    ap.add_argument("--opacity", type=float, default=0.5)
    ap.add_argument("--peer-only", action="store_true", help="skip surfcli even if importable")
    ap.add_argument("--json", default=None)
    return ap.parse_args(argv)


def _program(alpha: float, lists: bool = False):
    from surfcli.kernels import program as K
    from surfcli.pipeline import Program
    p = Program()
    p.set(K.P_SHADE, K.SHADE_VERTEX)          # the finished colour interpolated from the vertices
    p.set(K.P_BASE, K.BASE_LIT)
    p.set(K.P_COLOR, 0)
    p.set(K.P_BLEND, K.BLEND_LISTS if lists else K.BLEND_DEPTH)
    p.uni[K.U_ALPHA_FRONT] = p.uni[K.U_ALPHA_BACK] = alpha
    p.color(K.U_BG, (1.0, 1.0, 1.0))
    return p


def main(argv=None) -> dict:
    args = parse_args(argv)
    W, H = common.parse_size(args.size)
    n = args.layers
    res: dict = {"benchmark": "blend", "size": f"{W}x{H}", "layers": n, "opacity": args.opacity,
                 "repeats": args.repeats, "threads": args.threads}
    print(f"blend: {n} full-screen layers at {W}x{H}, opacity {args.opacity:g}; "
          f"{n * W * H / 1e6:.1f} M fragments per frame", flush=True)

    blended = None
    if args.peer_only:
        common.skip_ours("--peer-only")
        res["ours_skipped"] = "--peer-only"
    else:
        mod, why = common.import_ours("raster")
        if mod is not None and hasattr(mod.raster, "rasterize_blended"):
            blended = mod.raster.rasterize_blended
        else:
            why = why or "surfcli.raster has no rasterize_blended"
            common.skip_ours(why)
            res["ours_skipped"] = why

    lp = peers.open_llvmpipe(args.threads, res)
    clip, faces, colors = peers.fill_layer_geometry(n, "back_to_front")
    scene = None
    if lp is not None:
        scene = lp.blend_scene(clip, faces, colors, args.opacity, W, H)
        scene.draw_once()                       # warm-up

    ours = None
    if blended is not None:
        from surfcli.workers import Workers
        workers = Workers(args.threads).__enter__()
        prog = _program(args.opacity)
        pts = np.ascontiguousarray(clip[:, :3])

        def ours(order_faces):
            t0 = time.perf_counter()
            image, stats = blended(pts, order_faces, 0, W, H, 1, np.eye(4), prog, colors, workers=workers)
            return time.perf_counter() - t0, image, stats

        first, _, _ = ours(faces)
        res["ours_first_call_s"] = first
        print(f"ours warm-up call: {first:.3f} s", flush=True)

    ours_t, peer_t = [], []
    image = stats = None
    for rep in range(max(1, args.repeats)):
        for side in (["ours", "peer"] if rep % 2 == 0 else ["peer", "ours"]):
            if side == "ours" and ours is not None:
                t, image, stats = ours(faces)
                ours_t.append(t)
            elif side == "peer" and scene is not None:
                peer_t.append(scene.draw_once())
        line = f"  repeat {rep + 1}:"
        if ours_t:
            line += f" ours {ours_t[-1] * 1e3:8.1f} ms"
        if peer_t:
            line += f"  llvmpipe {peer_t[-1] * 1e3:8.1f} ms"
        print(line, flush=True)

    print()
    if ours_t:
        o = peers.median(ours_t)
        reversed_t = peers.median([ours(np.ascontiguousarray(faces[::-1]))[0] for _ in range(3)])
        res.update(ours_s=o, ours_front_to_back_s=reversed_t, layered_tiles=stats["layered_tiles"],
                   listed_fragments=stats["listed_fragments"])
        print(f"ours (exact)   : {o * 1e3:8.1f} ms  ({n * W * H / o / 1e6:.0f} M fragments/s; "
              f"given front to back: {reversed_t * 1e3:.1f} ms; {stats['layered_tiles']} tiles layered, "
              f"{stats['listed_fragments']} fragments listed)")
        lists_prog = _program(args.opacity, lists=True)
        t0 = time.perf_counter()
        blended(pts, faces, 0, W, H, 1, np.eye(4), lists_prog, colors, workers=workers)
        lists_t = time.perf_counter() - t0
        res["ours_lists_s"] = lists_t
        print(f"ours, every tile through the fragment lists (BLEND_LISTS, one run): {lists_t * 1e3:.1f} ms")
    if peer_t:
        p = peers.median(peer_t)
        res.update(peer_s=p)
        print(f"llvmpipe sorted: {p * 1e3:8.1f} ms  (min {min(peer_t) * 1e3:.1f}, max {max(peer_t) * 1e3:.1f})")
    if ours_t and peer_t:
        res["ratio"] = res["peer_s"] / res["ours_s"]
        print(f"ratio ours/llvmpipe speed: {res['ratio']:.2f}x  (>1 = surfcli faster; the issue's aim: >= 0.5x)")
    if image is not None and scene is not None:
        img, _ = scene.read(with_depth=False)
        diff = np.abs(image.astype(int) - img.astype(int))
        res.update(max_abs_diff=int(diff.max()), mean_abs_diff=float(diff.mean()))
        print(f"pictures: max |ours - llvmpipe| = {diff.max()} / 255, mean {diff.mean():.3f} "
              "(llvmpipe blends in 8 bits per layer)")
    if scene is not None:
        scene.release()
    common.write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
