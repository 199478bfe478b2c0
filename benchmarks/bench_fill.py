"""Fill rate: 64 full-screen depth-tested Gouraud layers, surfcli vs llvmpipe.

    python benchmarks/bench_fill.py [--layers 64] [--size 1920x1080] [--repeats 7]
                                    [--threads N] [--order back_to_front]

Each layer is a full-screen quad (two triangles, w = 1) with per-vertex
colours.  Drawn back to front (the default) every layer passes the depth test
LESS at every pixel and writes depth and colour: the worst case.  With
``--order front_to_back`` every layer after the first fails the test (the best
case, for comparison).  The same clip-space arrays feed both sides:

* ours: ``surfcli.raster.rasterize(clip, faces, W, H, varyings=colours)``
  (one warm-up call for the JIT); timed: the whole call.  It writes an NDC
  depth, a primitive id and 3 float32 varyings per pixel.
* peer: llvmpipe, timed clear + draw + glFinish; it writes 24-bit depth and
  RGBA8 colour per pixel.

Repeats alternate ours / peer in one process; Mpix/s = layers * W * H / median
seconds.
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
    ap.add_argument("--order", choices=["back_to_front", "front_to_back"], default="back_to_front")
    ap.add_argument("--peer-only", action="store_true", help="skip surfcli even if importable")
    ap.add_argument("--json", default=None)
    return ap.parse_args(argv)


def main(argv=None) -> dict:
    args = parse_args(argv)
    W, H = common.parse_size(args.size)
    n = args.layers
    pixels = n * W * H
    case = "worst case: every layer passes" if args.order == "back_to_front" else \
        "best case: layers after the first fail the depth test"
    res: dict = {"benchmark": "fill", "size": f"{W}x{H}", "layers": n, "order": args.order,
                 "repeats": args.repeats, "threads": args.threads}
    print(f"fill: {n} full-screen Gouraud layers at {W}x{H}, depth test LESS, "
          f"{args.order.replace('_', '-')} ({case}); {pixels / 1e6:.1f} Mpix per frame", flush=True)

    rasterize = None
    if args.peer_only:
        common.skip_ours("--peer-only")
        res["ours_skipped"] = "--peer-only"
    else:
        mod, why = common.import_ours("raster")
        if mod is not None:
            try:
                from surfcli.raster import rasterize
            except ImportError as exc:
                why = f"surfcli.raster has no rasterize yet ({exc})"
        if rasterize is None:
            common.skip_ours(why)
            res["ours_skipped"] = why

    lp = peers.open_llvmpipe(args.threads, res)

    clip, faces, colors = peers.fill_layer_geometry(n, args.order)

    scene = None
    if lp is not None:
        scene = lp.clip_scene(clip, faces, colors, W, H)
        scene.draw_once()                       # warm-up

    ours_out = None
    if rasterize is not None:
        t0 = time.perf_counter()
        ours_out = rasterize(clip, faces, W, H, varyings=colors, threads=args.threads)
        res["ours_first_call_s"] = time.perf_counter() - t0
        print(f"ours warm-up call (JIT): {res['ours_first_call_s']:.3f} s", flush=True)

    ours_t, peer_t = [], []
    for rep in range(max(1, args.repeats)):
        for side in (["ours", "peer"] if rep % 2 == 0 else ["peer", "ours"]):
            if side == "ours" and rasterize is not None:
                t0 = time.perf_counter()
                ours_out = rasterize(clip, faces, W, H, varyings=colors, threads=args.threads)
                ours_t.append(time.perf_counter() - t0)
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
        res.update(ours_s=o, ours_mpix_s=pixels / o / 1e6)
        print(f"ours rasterize : {o * 1e3:8.1f} ms  {pixels / o / 1e6:9.1f} Mpix/s")
    if peer_t:
        p = peers.median(peer_t)
        res.update(peer_s=p, peer_mpix_s=pixels / p / 1e6)
        print(f"llvmpipe       : {p * 1e3:8.1f} ms  {pixels / p / 1e6:9.1f} Mpix/s "
              f"(min {min(peer_t) * 1e3:.1f}, max {max(peer_t) * 1e3:.1f})")
    if ours_t and peer_t:
        res["ratio"] = res["peer_s"] / res["ours_s"]
        print(f"ratio ours/llvmpipe speed: {res['ratio']:.2f}x  (>1 = surfcli faster)")

    # Sanity: the nearest layer must be on top everywhere, on both sides.
    top_z = clip[-1, 2] if args.order == "back_to_front" else clip[0, 2]
    if ours_out is not None:
        prim = np.asarray(ours_out.prim)
        depth = np.asarray(ours_out.depth)
        empty = int((prim < 0).sum())
        dz = float(np.abs(depth - top_z).max())
        res.update(ours_empty_px=empty, ours_max_depth_err=dz)
        print(f"ours check: {empty} empty pixels, max |depth - {top_z:+.2f}| = {dz:.2e}")
        if scene is not None:
            img, _ = scene.read(with_depth=False)
            v = np.asarray(ours_out.varyings, dtype=np.float32)
            diff = np.abs(np.clip(v, 0, 1) * 255.0 - img.astype(np.float32))
            res["mean_abs_colour_diff"] = float(diff.mean())
            print(f"colour agreement: mean |ours*255 - llvmpipe| = {diff.mean():.2f} / 255")
    if scene is not None:
        scene.release()
    common.write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
