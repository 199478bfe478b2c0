"""A textured mesh with trilinear filtering: surfcli against llvmpipe with the same texture and mip levels.

    python benchmarks/bench_texture.py [--repeats 7] [--threads N] [--size 1920x1080]
                                       [--mesh fuze|capsule|PATH] [--shade none,gouraud]
                                       [--filter trilinear] [--peer-only]

The shared fuze bottle (fuze.obj, its MTL's ``map_Kd`` "fuze uv.jpg",
1,000 triangles) or capsule (capsule.obj with capsule0.jpg, 10,000
triangles), drawn at 1920x1080, aa 1, GL_LINEAR_MIPMAP_LINEAR, GL_REPEAT.
Two runs by default: ``--shade none`` (the texture itself) and Gouraud (lit).

* ours: ``surfcli.render_file(path, shade=..., texture_filter="trilinear",
  aa=1)``, the file's texture used automatically; one warm-up call per
  shade, then per repeat ``frame.timings["raster"]`` (transform, clip,
  setup, fill and the deferred per-sample texturing and shading) and the
  whole call (it also loads the file and decodes the image: ``load``, and
  builds the mip pyramid: ``shade``; both printed).
* peer: llvmpipe drawing the mesh surfcli rasterized (``frame.mesh``:
  vertices, texture coordinates, faces), with the same camera and a texture
  holding exactly surfcli's mip levels (``surfcli.texture.pyramid``),
  uploaded level by level, rows flipped since GL's row 0 is the bottom; so
  both filter the same data.  c0 = texel x the material's colour; lit: the
  lighting model evaluated per vertex in the vertex shader for both sides
  (surfcli's lights, as the eye-space table), D and S clamped and
  interpolated, colour = clamp(D c0 + S).  Timed: clear + draw + glFinish.

Repeats alternate ours / peer (order flipped every repeat) in one process;
medians and ratios are printed.  The images are compared (coverage IoU,
colour difference where both drew).  They should agree closely; small
differences are expected where the texture is minified, since GL takes the
texture-coordinate derivatives as differences across 2x2 pixel quads while
surfcli computes them exactly per pixel, so the level of detail differs a
little.  A large difference with --filter trilinear but not with bilinear
points at surfcli's level of detail.  Images go to benchmarks/out/.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
import peers   # noqa: E402

MESHES = {"fuze": "fuze.obj", "capsule": "capsule.obj"}     # in ../shared/meshes
FILTERS = ("nearest", "bilinear", "trilinear")


def parse_args(argv=None):
    ap = peers.argument_parser(__doc__)
    ap.add_argument("--mesh", default="fuze",
                    help="fuze, capsule (from ../shared/meshes) or the path of a textured mesh file")
    ap.add_argument("--shade", default="none,gouraud",
                    help="comma-separated shade modes to run: none and/or gouraud (the peer has these two)")
    ap.add_argument("--filter", choices=FILTERS, default="trilinear", help="texture filter, both sides")
    ap.add_argument("--specular", type=float, default=None,
                    help="KS for the lit runs (default: surfcli's, 0 with Gouraud)")
    ap.add_argument("--peer-only", action="store_true", help="skip surfcli even if importable")
    ap.add_argument("--out", type=Path, default=common.OUT_DIR, help="where the images are written")
    ap.add_argument("--json", default=None, help="also write the results here")
    return ap.parse_args(argv)


def mesh_path(name: str) -> Path:
    path = common.DEFAULT_MESH.parent / MESHES[name] if name in MESHES else Path(name)
    if not path.exists():
        raise SystemExit(f"mesh not found: {path} (use --mesh fuze, capsule or a path)")
    return path


def textured_material(mesh):
    """(index, Material) of the one textured material the faces use (the peer draws one texture)."""
    used = np.unique(mesh.face_material) if mesh.face_material is not None else np.array([0])
    textured = [int(k) for k in used if k < len(mesh.materials) and mesh.materials[k].texture is not None]
    if len(used) != 1 or len(textured) != 1:
        raise SystemExit(f"the peer draws one textured material; the faces of this mesh use {len(used)} "
                         f"materials, {len(textured)} of them textured")
    return textured[0], mesh.materials[textured[0]]


class _PeerOnlyMesh:
    """What the peer needs, from trimesh, when surfcli is not importable (a stand-in)."""

    def __init__(self, path: Path):
        import trimesh
        tm = trimesh.load(str(path), force="mesh")
        self.vertices = np.asarray(tm.vertices, dtype=np.float64)
        self.faces = np.asarray(tm.faces, dtype=np.int32)
        self.uv = np.asarray(tm.visual.uv, dtype=np.float32)
        self.normals = np.asarray(tm.vertex_normals, dtype=np.float32)
        image = np.asarray(tm.visual.material.image.convert("RGBA"), dtype=np.uint8)
        self.texels = np.ascontiguousarray(image.reshape(-1, 4))
        self.levels = np.array([[0, image.shape[1], image.shape[0]]])   # GL generates the other levels


def main(argv=None) -> dict:
    args = parse_args(argv)
    W, H = common.parse_size(args.size)
    path = mesh_path(args.mesh)
    shades = [s.strip() for s in args.shade.split(",") if s.strip()]
    bad = [s for s in shades if s not in ("none", "gouraud")]
    if bad or not shades:
        raise SystemExit(f"--shade: none and/or gouraud, got {args.shade!r}")
    res: dict = {"benchmark": "texture", "mesh": path.name, "size": f"{W}x{H}", "repeats": args.repeats,
                 "threads": args.threads, "filter": args.filter, "shades": {}}

    surfcli, why = (None, "--peer-only") if args.peer_only else \
        common.import_ours("mesh", "render", "shading", "texture")
    if surfcli is not None and not all(hasattr(surfcli.render, f) for f in ("_lights", "_eye")):
        surfcli, why = None, "surfcli.render lacks _lights/_eye (needed for the peer's lights)"
    lp, runnable = peers.open_sides(surfcli, why, args.threads, res)
    if not runnable:
        return res

    def options(shade, cam=None):
        opts = dict(shade=shade, texture_filter=args.filter, aa=1, size=(W, H), threads=args.threads)
        if shade != "none" and args.specular is not None:
            opts["specular"] = args.specular
        if cam is not None:
            opts["camera"] = cam
        return opts

    # ---- ours: one warm-up call per shade; the camera, mesh and lights the peer copies
    frames, cam, drawn = {}, None, None
    lights = {}
    if surfcli is not None:
        from surfcli import render as R
        from surfcli.shading import eye_space_table
        from surfcli.texture import pyramid
        for shade in shades:
            t0 = time.perf_counter()
            frames[shade] = fr = surfcli.render_file(path, **options(shade, cam))
            first = time.perf_counter() - t0
            res["shades"][shade] = {"ours_first_call_s": first, "ours_first_timings": dict(fr.timings)}
            print(f"ours warm-up call, shade {shade}: {first:.3f} s; timings: "
                  + ", ".join(f"{k}={v:.4f}" for k, v in fr.timings.items()), flush=True)
            cam = cam or fr.camera
            drawn = drawn or fr.mesh
            if shade != "none":
                # the lights as render() resolved them, moved into eye space (see bench_phong)
                settings = surfcli.settings_from(**options(shade, cam))
                sphere = R.bounding_sphere(fr.mesh.vertices, R.used_mask(fr.mesh))
                lights[shade] = (eye_space_table(R._lights(settings, cam, sphere), cam.view),
                                 settings.specular_ks(), float(settings.shininess))
        view, proj = np.asarray(cam.view, np.float64), np.asarray(cam.projection, np.float64)
        W, H = int(cam.width), int(cam.height)
        ortho = bool(R._eye(cam)[1])
        _, material = textured_material(drawn)
        pyr = pyramid(material.texture)
        texels, levels = pyr.texels, pyr.levels
        res["texture_size"] = f"{material.texture.width}x{material.texture.height}"
        material_rgb = np.asarray(material.color, dtype=np.float64)[:3]
        vertices, uv, faces = drawn.vertices, drawn.uv, drawn.faces
        normals = drawn.vertex_normals()
        background = R.rgb(surfcli.settings_from().background)
        print(f"texture: {Path(material.texture.source).name}, {material.texture.width}x{material.texture.height}, "
              f"{len(levels)} mip levels (surfcli's pyramid, uploaded to GL level by level); "
              f"material {material.name!r} colour ({', '.join(f'{c:.3g}' for c in material_rgb)})")
    else:
        pm = _PeerOnlyMesh(path)
        vertices, uv, faces, normals = pm.vertices, pm.uv, pm.faces, pm.normals
        texels, levels, material_rgb = pm.texels, pm.levels, np.ones(3)
        view, proj = peers.framing_camera(vertices, W, H)
        ortho, background = False, np.ones(3)
        lights = {s: (peers.default_rig_eye(), 0.0, 1.0) for s in shades if s != "none"}
        res["camera"] = "own"
        print("camera, lights and mip levels: the benchmark's stand-ins (surfcli unavailable)")
    ntri = len(faces)
    res.update(triangles=ntri, vertices=len(vertices), mip_levels=len(levels))
    print(f"mesh: {path.name}, {ntri:,} triangles, {len(vertices):,} vertices at {W}x{H}, "
          f"filter {args.filter}, repeat wrap, aa=1; shades: {', '.join(shades)}", flush=True)

    # ---- the peer's scenes, one per shade
    scenes = {}
    if lp is not None:
        for shade in shades:
            lit = {}
            if shade != "none":
                table, ks, shininess = lights[shade]
                lit = dict(normals_world=normals, lights_eye=table, ks=ks, shininess=shininess, ortho=ortho)
            scenes[shade] = lp.texture_scene(vertices, uv, faces, view, proj, texels, levels, material_rgb, W, H,
                                             filter=args.filter, wrap="repeat", background=background, **lit)
            scenes[shade].draw_once()                      # warm-up: shader JIT, first touch

    # ---- alternating repeats
    ours = {s: {"raster": [], "call": [], "load": [], "shade": []} for s in shades}
    peer_times = {s: [] for s in shades}
    for rep in range(max(1, args.repeats)):
        line = f"  repeat {rep + 1}:"
        for shade in shades:
            for side in (("ours", "peer") if rep % 2 == 0 else ("peer", "ours")):
                if side == "ours" and surfcli is not None:
                    t0 = time.perf_counter()
                    frames[shade] = fr = surfcli.render_file(path, **options(shade, cam))
                    o = ours[shade]
                    o["call"].append(time.perf_counter() - t0)
                    for k in ("raster", "load", "shade"):
                        o[k].append(float(fr.timings.get(k, 0.0)))
                elif side == "peer" and shade in scenes:
                    peer_times[shade].append(scenes[shade].draw_once())
            line += f"  [{shade}]"
            o = ours[shade]
            if o["raster"]:
                line += f" ours raster {o['raster'][-1] * 1e3:6.1f} ms (call {o['call'][-1] * 1e3:6.1f})"
            if peer_times[shade]:
                line += f" llvmpipe {peer_times[shade][-1] * 1e3:6.1f} ms"
        print(line, flush=True)

    # ---- figures and images
    for shade in shades:
        r = res["shades"].setdefault(shade, {})
        print(f"\nshade {shade}:")
        o = ours[shade]
        if o["raster"]:
            med = {k: peers.median(v) for k, v in o.items()}
            r.update(ours_raster_s=med["raster"], ours_call_s=med["call"], ours_load_s=med["load"],
                     ours_shade_s=med["shade"])
            print(f"ours  raster stage : {med['raster'] * 1e3:8.1f} ms  (median of {len(o['raster'])}; "
                  "transform, fill, texturing and shading)")
            print(f"ours  render_file  : {med['call'] * 1e3:8.1f} ms  (whole call; of it "
                  f"load {med['load'] * 1e3:.1f} ms, shade {med['shade'] * 1e3:.1f} ms)")
        p = peer_times[shade]
        if p:
            r.update(peer_s=peers.median(p), peer_min_s=min(p), peer_max_s=max(p))
            print(f"llvmpipe draw      : {r['peer_s'] * 1e3:8.1f} ms  (median of {len(p)}, "
                  f"min {min(p) * 1e3:.1f}, max {max(p) * 1e3:.1f})")
        if o["raster"] and p:
            r["ratio_raster"] = r["peer_s"] / r["ours_raster_s"]
            r["ratio_call"] = r["peer_s"] / r["ours_call_s"]
            print(f"ratio ours/llvmpipe speed: raster stage {r['ratio_raster']:.2f}x, "
                  f"whole render_file {r['ratio_call']:.2f}x  (>1 = surfcli faster)")
        if shade in scenes:
            img, depth = scenes[shade].read()
            stem = f"texture_{path.stem}_{shade}"
            common.save_png(args.out / f"{stem}_llvmpipe.png", img)
            if shade in frames:
                fr = frames[shade]
                ocol = np.asarray(fr.color)
                common.save_png(args.out / f"{stem}_ours.png", ocol)
                stats, diff = peers.image_agreement(ocol, np.isfinite(np.asarray(fr.depth)), img, np.isfinite(depth))
                r.update(stats)
                print("\n".join(peers.agreement_lines(stats)))
                if diff is not None:
                    common.save_png(args.out / f"{stem}_diff_x16.png", diff)
            scenes[shade].release()

    common.write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
