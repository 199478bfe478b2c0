"""Phong shading with Blinn-Phong highlights: surfcli against the same model as a GLSL shader on llvmpipe.

    python benchmarks/bench_phong.py [--repeats 7] [--threads N] [--size 1920x1080]
                                     [--subdivide 3] [--mesh PATH] [--specular 0.3]
                                     [--shininess 40] [--peer-only]

The shared Stanford bunny subdivided three times with trimesh (1,043,264
triangles), drawn at 1920x1080, aa 1, with per-sample lighting and specular
highlights.  Both sides get the same vertex normals (surfcli's averaged
vertex normals, computed once and handed to both).

* ours: ``surfcli.render_mesh(mesh, shade="phong", specular=KS,
  shininess=P, aa=1)``; one warm-up call, then per repeat
  ``frame.timings["raster"]`` (transform, clip, setup, fill and the deferred
  per-sample shading, resolved tile by tile) and the whole call.
* peer: llvmpipe with a GLSL fragment shader evaluating the same lighting
  model (``surfcli/kernels/lighting.py``; ``peers._LIGHT_GLSL``) with the
  same lights: surfcli's default rig resolved for this mesh and camera, as
  the eye-space light table the render used.  The vertex shader passes the
  eye-space position and normal; the fragment renormalises the normal and
  flips it on back faces.  Same camera (``frame.camera``).  Timed: clear +
  draw + glFinish.

Repeats alternate ours / peer (order flipped every repeat) in one process;
medians and ratios are printed.  Since the model is the same, the two images
should agree closely: the script prints the coverage IoU and the colour
difference where both drew (all such pixels, and the interior ones away from
silhouettes), and writes both images and an amplified difference image to
benchmarks/out/.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
import peers   # noqa: E402

# --peer-only stand-in for surfcli's default colour (#5c9cd6); the lights: peers.default_rig_eye().
_FALLBACK_BASE = (0x5c / 255, 0x9c / 255, 0xd6 / 255)


def parse_args(argv=None):
    ap = peers.argument_parser(__doc__)
    ap.add_argument("--subdivide", type=int, default=3)
    ap.add_argument("--mesh", type=Path, default=common.DEFAULT_MESH)
    ap.add_argument("--specular", type=float, default=0.3, help="KS, the highlight strength (0..1)")
    ap.add_argument("--shininess", type=float, default=40.0, help="P, the Blinn-Phong exponent (1..1000)")
    ap.add_argument("--peer-only", action="store_true", help="skip surfcli even if importable")
    ap.add_argument("--out", type=Path, default=common.OUT_DIR, help="where the images are written")
    ap.add_argument("--json", default=None, help="also write the results here")
    return ap.parse_args(argv)


def vertex_normals(vertices, faces, surfcli) -> np.ndarray:
    """(n, 3) float32 unit normals, area-weighted averages of the face normals (surfcli's when available)."""
    if surfcli is not None:
        from surfcli.mesh import averaged_vertex_normals
        return np.ascontiguousarray(averaged_vertex_normals(vertices, faces), dtype=np.float32)
    cross = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    acc = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(acc, faces[:, k], cross)
    return (acc / np.maximum(np.linalg.norm(acc, axis=1, keepdims=True), 1e-300)).astype(np.float32)


def main(argv=None) -> dict:
    args = parse_args(argv)
    W, H = common.parse_size(args.size)
    ks, shininess = float(args.specular), float(args.shininess)
    res: dict = {"benchmark": "phong", "size": f"{W}x{H}", "repeats": args.repeats, "threads": args.threads,
                 "specular": ks, "shininess": shininess}

    surfcli, why = (None, "--peer-only") if args.peer_only else common.import_ours("mesh", "render", "shading")
    if surfcli is not None and not all(hasattr(surfcli.render, f) for f in ("_lights", "_eye", "_base_colors")):
        surfcli, why = None, "surfcli.render lacks _lights/_eye/_base_colors (needed for the peer's lights)"
    lp, runnable = peers.open_sides(surfcli, why, args.threads, res)
    if not runnable:
        return res

    vertices, faces = common.load_mesh(args.mesh, args.subdivide)
    normals = vertex_normals(vertices, faces, surfcli)
    ntri = len(faces)
    res.update(triangles=ntri, vertices=len(vertices))
    print(f"triangles: {ntri:,} at {W}x{H}, Phong, specular KS={ks:g}, shininess P={shininess:g}, aa=1", flush=True)

    options = dict(shade="phong", specular=ks, shininess=shininess, aa=1, size=(W, H), threads=args.threads)
    frame = cam = mesh = None
    if surfcli is not None:
        from surfcli import render as R
        from surfcli.mesh import Mesh
        from surfcli.shading import eye_space_table
        mesh = Mesh(vertices=vertices, faces=faces, normals=normals)
        t0 = time.perf_counter()
        frame = surfcli.render_mesh(mesh, **options)
        res["ours_first_call_s"] = time.perf_counter() - t0
        res["ours_first_timings"] = dict(frame.timings)
        print(f"ours warm-up call: {res['ours_first_call_s']:.3f} s; timings: "
              + ", ".join(f"{k}={v:.4f}" for k, v in frame.timings.items()), flush=True)
        cam = frame.camera
        view, proj = np.asarray(cam.view, np.float64), np.asarray(cam.projection, np.float64)
        W, H = int(cam.width), int(cam.height)
        # The lights exactly as render() resolved them: the rig for these settings,
        # placed for this camera and the bounding sphere of the mesh as rasterized,
        # moved into eye space the way the Phong program gets them.
        settings = surfcli.settings_from(**options)
        drawn = frame.mesh
        sphere = R.bounding_sphere(drawn.vertices, R.used_mask(drawn))
        lights = eye_space_table(R._lights(settings, cam, sphere), cam.view)
        ortho = bool(R._eye(cam)[1])
        front, back = (np.asarray(c, dtype=np.float64).reshape(-1)[:3] for c in R._base_colors(drawn, settings))
        background = R.rgb(settings.background)
    else:
        view, proj = peers.framing_camera(vertices, W, H)
        lights, ortho = peers.default_rig_eye(), False
        front = back = np.asarray(_FALLBACK_BASE)
        background = np.ones(3)
        res["camera"] = "own"
        print("camera and lights: the benchmark's stand-ins (surfcli unavailable)")
    res["lights_eye"] = np.asarray(lights).tolist()
    print("lights (eye space; kind, I0, rgb, e, p, min_distance):")
    for row in np.asarray(lights):
        print("  " + " ".join(f"{x:8.4g}" for x in row))

    scene = None
    if lp is not None:
        scene = lp.phong_scene(vertices, normals, faces, view, proj, lights, front, back, ks, shininess, W, H,
                               ortho=ortho, background=background)
        scene.draw_once()                                  # warm-up: shader JIT, first touch

    ours_raster, ours_call, ours_shade, peer_times = [], [], [], []
    for rep in range(max(1, args.repeats)):
        for side in (("ours", "peer") if rep % 2 == 0 else ("peer", "ours")):
            if side == "ours" and surfcli is not None:
                t0 = time.perf_counter()
                frame = surfcli.render_mesh(mesh, camera=cam, **options)
                ours_call.append(time.perf_counter() - t0)
                ours_raster.append(float(frame.timings["raster"]))
                ours_shade.append(float(frame.timings.get("shade", 0.0)))
            elif side == "peer" and scene is not None:
                peer_times.append(scene.draw_once())
        line = f"  repeat {rep + 1}:"
        if ours_raster:
            line += f" ours raster {ours_raster[-1] * 1e3:8.1f} ms (call {ours_call[-1] * 1e3:8.1f} ms)"
        if peer_times:
            line += f"  llvmpipe {peer_times[-1] * 1e3:8.1f} ms"
        print(line, flush=True)

    print()
    print(f"triangles submitted: {ntri:,}")
    if ours_raster:
        r, c, s = peers.median(ours_raster), peers.median(ours_call), peers.median(ours_shade)
        res.update(ours_raster_s=r, ours_call_s=c, ours_shade_s=s,
                   ours_raster_mtri_s=ntri / r / 1e6, ours_call_mtri_s=ntri / c / 1e6)
        print(f"ours  raster stage : {r * 1e3:9.1f} ms  {ntri / r / 1e6:8.2f} Mtri/s  "
              f"(median of {len(ours_raster)}; transform, fill and per-sample shading)")
        print(f"ours  render_mesh  : {c * 1e3:9.1f} ms  {ntri / c / 1e6:8.2f} Mtri/s  "
              f"(whole call; of it the shade stage, the eye-space varyings: {s * 1e3:.1f} ms)")
    if peer_times:
        p = peers.median(peer_times)
        res.update(peer_s=p, peer_mtri_s=ntri / p / 1e6, peer_min_s=min(peer_times), peer_max_s=max(peer_times))
        print(f"llvmpipe draw      : {p * 1e3:9.1f} ms  {ntri / p / 1e6:8.2f} Mtri/s  "
              f"(median of {len(peer_times)}, min {min(peer_times) * 1e3:.1f}, max {max(peer_times) * 1e3:.1f})")
    if ours_raster and peer_times:
        res["ratio_raster"] = res["peer_s"] / res["ours_raster_s"]
        res["ratio_call"] = res["peer_s"] / res["ours_call_s"]
        print(f"ratio ours/llvmpipe speed: raster stage {res['ratio_raster']:.2f}x, "
              f"whole render_mesh {res['ratio_call']:.2f}x  (>1 = surfcli faster)")

    if scene is not None:
        img, depth = scene.read()
        common.save_png(args.out / "phong_llvmpipe.png", img)
        if frame is not None:
            ocol = np.asarray(frame.color)
            common.save_png(args.out / "phong_ours.png", ocol)
            stats, diff = peers.image_agreement(ocol, np.isfinite(np.asarray(frame.depth)), img, np.isfinite(depth))
            res.update(stats)
            print("\n".join(peers.agreement_lines(stats)))
            if diff is not None:
                common.save_png(args.out / "phong_diff_x16.png", diff)
        scene.release()

    common.write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
