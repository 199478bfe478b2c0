"""Triangle throughput: surfcli's rasterizer vs Mesa llvmpipe on a ~1M-triangle mesh.

    python benchmarks/bench_raster.py [--repeats 7] [--threads N] [--size 1920x1080]
                                      [--subdivide 3] [--mesh PATH] [--peer-only]

The shared Stanford bunny (16,301 triangles) subdivided three times with
trimesh (x4 each time: 1,043,264 triangles), drawn at 1920x1080 with Gouraud
shading, no anti-aliasing.

* ours: ``surfcli.render_mesh``; one warm-up call (JIT compile or cache load,
  reported), then ``frame.timings["raster"]`` per repeat (transform, clip,
  setup, rasterization) and the whole call's wall time.
* peer: llvmpipe drawing the same vertices with the same camera
  (``frame.camera.view`` / ``.projection``) and our ``frame.vertex_colors`` as
  a smooth varying; timed clear + draw + glFinish, i.e. llvmpipe's transform,
  clip, setup, rasterization and Gouraud fill.

Repeats alternate ours / peer (order flipped every repeat) in one process;
medians and ratios are printed.  The images are compared pixel by pixel for
coverage (drawn vs background) as a check that both drew the same thing, and
written to benchmarks/out/.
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
    ap.add_argument("--subdivide", type=int, default=3)
    ap.add_argument("--mesh", type=Path, default=common.DEFAULT_MESH)
    ap.add_argument("--peer-only", action="store_true", help="skip surfcli even if importable")
    ap.add_argument("--kernel", action="store_true",
                    help="ours = surfcli.raster.rasterize on clip coordinates computed before the timing "
                         "(no render_mesh, no world->clip transform), with the benchmark's own camera")
    ap.add_argument("--out", type=Path, default=common.OUT_DIR, help="where the two images are written")
    ap.add_argument("--json", default=None, help="also write the results here")
    return ap.parse_args(argv)


def coverage_of_ours(frame) -> np.ndarray:
    depth = getattr(frame, "depth", None)
    if depth is not None:
        depth = np.asarray(depth)
        cov = np.isfinite(depth)
        if not cov.all():
            return cov
    # No +inf in the depth buffer: fall back to "colour differs from the background"
    # (the colour of the top-left pixel).
    color = np.asarray(frame.color)
    return (color != color[0, 0]).any(axis=2)


class _KernelFrame:
    """What the comparison below needs from a frame, made from a RasterResult (--kernel)."""

    def __init__(self, r):
        self.depth = np.asarray(r.depth)
        v = np.clip(np.nan_to_num(np.asarray(r.varyings, dtype=np.float32)), 0.0, 1.0)
        self.color = np.rint(v * 255).astype(np.uint8)
        self.color[~np.isfinite(self.depth)] = 0


def main(argv=None) -> dict:
    args = parse_args(argv)
    W, H = common.parse_size(args.size)
    res: dict = {"benchmark": "raster", "size": f"{W}x{H}", "repeats": args.repeats,
                 "threads": args.threads}

    surfcli, why = (None, "--peer-only") if args.peer_only else common.import_ours("mesh")
    kernel = None
    if surfcli is not None and args.kernel:
        try:
            from surfcli.raster import rasterize as kernel
            res["mode"] = "kernel"
        except ImportError as exc:
            surfcli, why = None, f"surfcli.raster has no rasterize yet ({exc})"
    elif surfcli is not None and not hasattr(surfcli, "render_mesh"):
        surfcli, why = None, "surfcli has no render_mesh yet"
    lp, runnable = peers.open_sides(surfcli, why, args.threads, res)
    if not runnable:
        return res

    vertices, faces = common.load_mesh(args.mesh, args.subdivide)
    ntri = len(faces)
    res["triangles"] = ntri
    res["vertices"] = len(vertices)
    print(f"triangles: {ntri:,} ({ntri} exactly) at {W}x{H}, Gouraud, aa=1", flush=True)

    ours_raster, ours_call = [], []
    mesh = frame = None
    clip = None
    if kernel is not None:
        view, proj = peers.framing_camera(vertices, W, H)
        colors = peers.headlight_colors(vertices, faces, view)
        clip = np.c_[vertices, np.ones(len(vertices))] @ (proj @ view).T
        t0 = time.perf_counter()
        frame = _KernelFrame(kernel(clip, faces, W, H, varyings=colors, threads=args.threads))
        res["ours_first_call_s"] = time.perf_counter() - t0
        res["camera"] = "own"
        print(f"--kernel: ours = surfcli.raster.rasterize on precomputed clip coordinates, "
              f"the benchmark's own camera; warm-up call {res['ours_first_call_s']:.3f} s", flush=True)
    elif surfcli is not None:
        from surfcli.mesh import Mesh
        mesh = Mesh(vertices=vertices, faces=faces)
        t0 = time.perf_counter()
        frame = surfcli.render_mesh(mesh, size=(W, H), shade="gouraud", aa=1, threads=args.threads)
        first = time.perf_counter() - t0
        compile_s = frame.timings.get("compile")
        res["ours_first_call_s"] = first
        res["ours_compile_s"] = compile_s
        res["ours_first_timings"] = dict(frame.timings)
        jit_load = frame.timings.get("jit-load")
        print(f"ours warm-up call: {first:.3f} s; compile: "
              + (f"{compile_s:.3f} s" if compile_s is not None else "none (JIT cache hit"
                 + (f", jit-load {jit_load:.3f} s)" if jit_load is not None else ")"))
              + "; timings: " + ", ".join(f"{k}={v:.4f}" for k, v in frame.timings.items()), flush=True)
        cam = frame.camera
        view, proj = np.asarray(cam.view, np.float64), np.asarray(cam.projection, np.float64)
        W, H = int(cam.width), int(cam.height)
        colors = np.asarray(frame.vertex_colors, dtype=np.float32)
        if colors.size and colors.max() > 1.5:          # given as 0..255
            colors = colors / 255.0
    else:
        cam = None
        view, proj = peers.framing_camera(vertices, W, H)
        colors = peers.headlight_colors(vertices, faces, view)
        res["camera"] = "own"
        print("camera: the benchmark's own look-at + perspective (surfcli's camera unavailable)")

    scene = None
    peer_times = []
    if lp is not None:
        scene = lp.mesh_scene(vertices.astype(np.float32), faces, colors, view, proj, W, H)
        scene.draw_once()                                  # warm-up: shader JIT, first touch

    def run_ours():
        if kernel is not None:
            t0 = time.perf_counter()
            out = kernel(clip, faces, W, H, varyings=colors, threads=args.threads)
            ours_call.append(time.perf_counter() - t0)
            ours_raster.append(ours_call[-1])
            return _KernelFrame(out)
        t0 = time.perf_counter()
        fr = surfcli.render_mesh(mesh, camera=cam, size=(W, H), shade="gouraud", aa=1,
                                 threads=args.threads)
        ours_call.append(time.perf_counter() - t0)
        ours_raster.append(float(fr.timings["raster"]))
        return fr

    for rep in range(max(1, args.repeats)):
        sides = ["ours", "peer"] if rep % 2 == 0 else ["peer", "ours"]
        for side in sides:
            if side == "ours" and surfcli is not None:
                frame = run_ours()
            elif side == "peer" and scene is not None:
                peer_times.append(scene.draw_once())
        line = f"  repeat {rep + 1}:"
        if ours_raster and kernel is not None:
            line += f" ours rasterize() {ours_raster[-1] * 1e3:8.1f} ms"
        elif ours_raster:
            line += f" ours raster {ours_raster[-1] * 1e3:8.1f} ms (call {ours_call[-1] * 1e3:8.1f} ms)"
        if peer_times:
            line += f"  llvmpipe {peer_times[-1] * 1e3:8.1f} ms"
        print(line, flush=True)

    print()
    print(f"triangles submitted: {ntri:,}")
    if ours_raster:
        r, c = peers.median(ours_raster), peers.median(ours_call)
        res.update(ours_raster_s=r, ours_call_s=c, ours_raster_mtri_s=ntri / r / 1e6,
                   ours_call_mtri_s=ntri / c / 1e6)
        label = "ours  rasterize()  " if kernel is not None else "ours  raster stage "
        print(f"{label}: {r * 1e3:9.1f} ms  {ntri / r / 1e6:8.2f} Mtri/s  (median of {len(ours_raster)})")
        if kernel is None:
            print(f"ours  render_mesh  : {c * 1e3:9.1f} ms  {ntri / c / 1e6:8.2f} Mtri/s  (whole call)")
        else:
            res.pop("ours_call_s"), res.pop("ours_call_mtri_s")
    if peer_times:
        p = peers.median(peer_times)
        res.update(peer_s=p, peer_mtri_s=ntri / p / 1e6,
                   peer_min_s=min(peer_times), peer_max_s=max(peer_times))
        print(f"llvmpipe draw      : {p * 1e3:9.1f} ms  {ntri / p / 1e6:8.2f} Mtri/s  "
              f"(median of {len(peer_times)}, min {min(peer_times) * 1e3:.1f}, max {max(peer_times) * 1e3:.1f})")
    if ours_raster and peer_times:
        res["ratio_raster"] = res["peer_s"] / res["ours_raster_s"]
        if kernel is None:
            res["ratio_call"] = res["peer_s"] / res["ours_call_s"]
            print(f"ratio ours/llvmpipe speed: raster stage {res['ratio_raster']:.2f}x, "
                  f"whole render_mesh {res['ratio_call']:.2f}x  (>1 = surfcli faster)")
        else:
            print(f"ratio ours/llvmpipe speed: rasterize kernel {res['ratio_raster']:.2f}x  (>1 = surfcli faster)")

    if scene is not None:
        img, depth = scene.read()
        cov_peer = np.isfinite(depth)
        res["peer_covered_px"] = int(cov_peer.sum())
        print(f"llvmpipe covered pixels: {cov_peer.sum():,} of {W * H:,} ({cov_peer.mean():.1%})")
        common.save_png(args.out / "raster_llvmpipe.png", img)
        if frame is not None:
            cov_ours = coverage_of_ours(frame)
            agree = float((cov_ours == cov_peer).mean())
            both = cov_ours & cov_peer
            union = cov_ours | cov_peer
            iou = float(both.sum() / max(union.sum(), 1))
            res.update(coverage_agreement=agree, coverage_iou=iou, ours_covered_px=int(cov_ours.sum()))
            print(f"ours covered pixels    : {cov_ours.sum():,}")
            print(f"coverage agreement: {agree:.4%} of pixels; IoU of drawn pixels {iou:.4f}")
            ocol = np.asarray(frame.color)
            if both.any():
                dc = np.abs(ocol[both].astype(np.int16) - img[both].astype(np.int16))
                res["mean_abs_colour_diff"] = float(dc.mean())
                print(f"mean |colour difference| where both drew: {dc.mean():.2f} / 255 "
                      "(info: ours may shade/tone-map differently)")
            if frame.depth is not None and both.any():
                ours_d = np.asarray(frame.depth, np.float64)[both]
                if kernel is not None:            # RasterResult depth: NDC z
                    peer_d, what = depth[both].astype(np.float64), "NDC z"
                else:                             # Frame.depth: eye-space depth -z_eye
                    peer_d, what = peers.ndc_to_eye_depth(depth[both], proj), "eye depth"
                rel = np.abs(ours_d - peer_d) / np.maximum(np.abs(peer_d), 1e-30)
                res["median_rel_depth_diff"] = float(np.median(rel))
                print(f"median relative {what} difference where both drew: {np.median(rel):.2e}")
            common.save_png(args.out / "raster_ours.png", ocol)
        scene.release()

    common.write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
