"""Exact transparency (surfcli.kernels.blend), the opacity sources and transparent backgrounds.

The reference is the definition: every fragment of every sample, sorted
nearest first (ties by input order), composited with
C = sum_i a_i c_i prod_{j<i} (1 - a_j) + prod_i (1 - a_i) C_behind.
"""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

import surfcli
from surfcli.cli import cli
from surfcli.kernels import program as K
from surfcli.mesh import Mesh
from surfcli.pipeline import Program
from surfcli.render import BudgetError
from surfcli.texture import Material, Texture

SMALL = dict(size=(48, 36), aa=1, axes="none", aspect="equal")     # the bare surface


def cli_run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def material_program(colors, alphas, background=(1.0, 1.0, 1.0), bg_alpha=1.0, order=False) -> Program:
    """Unlit faces, each its own material's colour and alpha (no texture): colour and opacity
    exact per face, so the reference can state them."""
    p = Program()
    p.set(K.P_SHADE, K.SHADE_NONE)
    p.set(K.P_BASE, K.BASE_TEXTURE)
    p.set(K.P_UV, 0)
    p.set(K.P_DUV, 2)
    p.set(K.P_BLEND, K.BLEND_ORDER if order else K.BLEND_DEPTH)
    p.color(K.U_BG, background)
    p.uni[K.U_BG_ALPHA] = bg_alpha
    k = len(colors)
    p.mat = np.c_[np.asarray(colors, np.float32), np.asarray(alphas, np.float32), -np.ones(k), np.zeros(k)] \
        .astype(np.float32)
    p.mat_lv = np.zeros((k, 2), dtype=np.int64)
    p.face_mat = np.arange(k, dtype=np.int32)
    return p


def blended(points, faces, program, width, height, n_opaque=0, alpha=False, threads=None):
    from surfcli.raster import rasterize_blended
    from surfcli.workers import Workers
    with Workers(threads) as w:
        color, stats = rasterize_blended(points, faces, n_opaque, width, height, 1, np.eye(4), program,
                                         np.zeros((len(points), 2), np.float32), derivatives=2, workers=w,
                                         alpha=alpha)
    return color, stats


def reference(points, faces, colors, alphas, width, height, background=(1.0, 1.0, 1.0)):
    """(H, W, 3) float64: every triangle rasterized alone (its coverage and depth), each sample's
    fragments sorted by (depth, input index), composited front to back by the formula."""
    from surfcli.raster import rasterize
    depth = np.full((len(faces), height, width), np.inf)
    for t in range(len(faces)):
        one = rasterize(points, faces[t:t + 1], width, height, matrix=np.eye(4))
        depth[t] = np.where(one.prim >= 0, one.depth, np.inf)
    out = np.empty((height, width, 3))
    for j in range(height):
        for i in range(width):
            frags = [(depth[t, j, i], t) for t in range(len(faces)) if np.isfinite(depth[t, j, i])]
            frags.sort()
            c = np.zeros(3)
            through = 1.0
            for _, t in frags:
                c += through * alphas[t] * np.asarray(colors[t])
                through *= 1.0 - alphas[t]
            out[j, i] = c + through * np.asarray(background)
    return out


def flat_triangles(rng, m):
    """m random triangles in NDC, each at its own depth (float32 values, so every path computes
    the same depth bits), overlapping a lot."""
    pts = rng.uniform(-1.1, 1.1, size=(3 * m, 3))
    z = rng.permutation(np.linspace(-0.9, 0.9, m)).astype(np.float32).astype(np.float64)
    pts[:, 2] = np.repeat(z, 3)
    faces = np.arange(3 * m, dtype=np.int32).reshape(m, 3)
    return pts, faces


def test_equals_the_sorted_reference():
    rng = np.random.default_rng(3)
    m = 16
    pts, faces = flat_triangles(rng, m)
    colors = rng.uniform(0, 1, size=(m, 3))
    alphas = rng.uniform(0.2, 0.9, size=m)
    alphas[[2, 7]] = 1.0                                  # opaque ones among them, listed too
    W, H = 40, 32
    got, stats = blended(pts, faces, material_program(colors, alphas), W, H)
    want = reference(pts, faces, colors.astype(np.float32), alphas.astype(np.float32), W, H)
    assert stats["listed_fragments"] > W * H             # layers over layers
    diff = np.abs(got.astype(int) - np.round(want * 255)).max()
    assert diff <= 1, diff                                # the bytes of the same numbers (rounding aside)
    # drawing them in input order with "over" (the painter's blending, unsorted) is another picture
    painter, _ = blended(pts, faces, material_program(colors, alphas, order=True), W, H)
    assert np.abs(painter.astype(int) - got.astype(int)).max() > 20


def test_a_stack_of_parallel_quads_matches_the_formula():
    n = 6
    quads = []
    for k in range(n):                                   # nearest (z = -0.5) to farthest, drawn in a jumbled order
        z = -0.5 + 0.2 * k
        quads.append([[-1, -1, z], [1, -1, z], [1, 1, z], [-1, 1, z]])
    order = [3, 0, 5, 1, 4, 2]
    pts = np.array([quads[k] for k in order], dtype=np.float64).reshape(-1, 3)
    faces = np.array([[4 * q, 4 * q + 1, 4 * q + 2] for q in range(n)] + [[4 * q, 4 * q + 2, 4 * q + 3]
                                                                           for q in range(n)], dtype=np.int32)
    colors = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [0, 1, 1], [1, 0, 1]], dtype=np.float64)
    alphas = np.array([0.5, 0.25, 0.75, 0.5, 0.3, 0.6])
    # each triangle its quad's material
    prog = material_program(np.r_[colors[order], colors[order]], np.r_[alphas[order], alphas[order]])
    got, _ = blended(pts, faces, prog, 16, 16)
    c = np.zeros(3)
    through = 1.0
    for k in range(n):                                   # the formula, nearest first
        c += through * alphas[k] * np.float32(colors[k])
        through *= 1 - alphas[k]
    c += through * 1.0
    assert np.abs(got.astype(int) - np.round(c * 255)).max() <= 1
    assert (got == got[8, 8]).all()


def vertex_color_program(alpha, mode) -> Program:
    """Unlit, the finished colour interpolated from the vertices, at one opacity (the layered path's kind)."""
    p = Program()
    p.set(K.P_SHADE, K.SHADE_VERTEX)
    p.set(K.P_BASE, K.BASE_LIT)
    p.set(K.P_COLOR, 0)
    p.set(K.P_BLEND, mode)
    p.uni[K.U_ALPHA_FRONT] = p.uni[K.U_ALPHA_BACK] = alpha
    p.color(K.U_BG, (1.0, 1.0, 1.0))
    return p


@pytest.mark.parametrize("order", ["back_to_front", "front_to_back"])
def test_layered_tiles_give_the_lists_bits(order):
    """Tiles whose transparent triangles lie in depth ranges apart are gathered without lists;
    the picture is the lists' bit for bit, and tiles where ranges overlap fall back to lists."""
    from surfcli.raster import rasterize_blended
    rng = np.random.default_rng(5)
    n = 12
    z = np.linspace(0.8, -0.8, n) if order == "back_to_front" else np.linspace(-0.8, 0.8, n)
    quads = []
    for k in range(n):
        x0, y0 = rng.uniform(-1.2, 0.2, 2)
        x1, y1 = x0 + rng.uniform(0.6, 1.4), y0 + rng.uniform(0.6, 1.4)
        quads.append([[x0, y0, z[k]], [x1, y0, z[k]], [x1, y1, z[k] + 0.01], [x0, y1, z[k] + 0.01]])
    quads.append([[-1, -1, -0.9], [1, -1, 0.9], [1, 1, 0.9], [-1, 1, -0.9]])       # through them all
    pts = np.array(quads, dtype=np.float64).reshape(-1, 3)
    faces = np.array([[4 * q, 4 * q + 1, 4 * q + 2] for q in range(n + 1)] + [[4 * q, 4 * q + 2, 4 * q + 3]
                                                                               for q in range(n + 1)], np.int32)
    colors = rng.uniform(0, 1, size=(len(pts), 3)).astype(np.float32)
    layered = {}
    keep = np.r_[np.arange(n), np.arange(n + 1, 2 * n + 1)]     # every face but the crossing quad's
    for crossing in (True, False):
        f = faces if crossing else faces[keep]
        out = {}
        for mode in (K.BLEND_DEPTH, K.BLEND_LISTS):
            out[mode] = rasterize_blended(pts, f, 0, 600, 40, 2, np.eye(4), vertex_color_program(0.45, mode), colors)
        assert np.array_equal(out[K.BLEND_DEPTH][0], out[K.BLEND_LISTS][0])
        assert out[K.BLEND_LISTS][1]["layered_tiles"] == 0
        layered[crossing] = out[K.BLEND_DEPTH][1]["layered_tiles"]
    # the crossing quad overlaps every layer's depths: the tiles it shares with them take the lists
    assert layered[False] == 3 * 5 > layered[True]          # 1200 x 80 samples: 3 x 5 tiles


def test_ties_in_depth_follow_the_input_order():
    pts = np.array([[-1, -1, 0.25], [3, -1, 0.25], [-1, 3, 0.25]] * 2, dtype=np.float64)
    faces = np.array([[0, 1, 2], [3, 4, 5]], dtype=np.int32)
    red_first, _ = blended(pts, faces, material_program([(1, 0, 0), (0, 0, 1)], [0.5, 0.5]), 8, 8)
    blue_first, _ = blended(pts, faces, material_program([(0, 0, 1), (1, 0, 0)], [0.5, 0.5]), 8, 8)
    # red over blue over white: (0.5 + 0.25 * 0 + 0.25, 0.25, 0.25 + 0.25): the first is in front
    assert tuple(red_first[4, 4]) == (191, 64, 128)
    assert tuple(blue_first[4, 4]) == (128, 64, 191)


def test_the_picture_does_not_depend_on_the_triangle_order():
    rng = np.random.default_rng(11)
    m = 40
    # tilted triangles through each other: the order changes across each one
    pts = rng.uniform(-1, 1, size=(3 * m, 3))
    faces = np.arange(3 * m, dtype=np.int32).reshape(m, 3)
    mats = tuple(Material("", (*rng.uniform(0, 1, 3), a), None, alpha_mode="BLEND")
                 for a in rng.uniform(0.3, 0.8, m))
    first = None
    for seed in range(4):
        perm = np.random.default_rng(seed).permutation(m) if seed else np.arange(m)
        mesh = Mesh(pts, faces[perm], materials=mats, face_material=np.arange(m, dtype=np.int32)[perm])
        for threads in (1, 2):
            f = surfcli.render_mesh(mesh, size=(64, 48), aa=2, shade="gouraud", threads=threads, elevation=20)
            if first is None:
                first = f.color
                assert f.stats["listed_fragments"] > 0
            assert np.array_equal(f.color, first), (seed, threads)


def test_opacity_from_the_options_and_the_inner_side_shows_through():
    ball = surfcli.param("cos(u)*sin(v)", "sin(u)*sin(v)", "cos(v)", u=(0, 6.283185307179586),
                         v=(0, 3.141592653589793), grid=(24, 24), color="white", back_color="red",
                         opacity=0.5, shade="none", **SMALL)
    opaque = surfcli.param("cos(u)*sin(v)", "sin(u)*sin(v)", "cos(v)", u=(0, 6.283185307179586),
                           v=(0, 3.141592653589793), grid=(24, 24), color="white", back_color="red",
                           shade="none", **SMALL)
    centre = ball.color[18, 24].astype(int)
    assert tuple(opaque.color[18, 24]) in ((255, 255, 255), (255, 0, 0))        # one side faces us
    # one wall seen from outside, the other from inside: white and red at 0.5 over white, either way
    # 0.5 (1, 1, 1) + 0.25 (1, 0, 0) + 0.25 or 0.5 (1, 0, 0) + 0.25 (1, 1, 1) + 0.25
    assert abs(centre - np.array([255, 128, 128])).max() <= 1
    # --back-opacity 0: the inner side is not drawn at all
    clear_back = surfcli.param("cos(u)*sin(v)", "sin(u)*sin(v)", "cos(v)", u=(0, 6.283185307179586),
                               v=(0, 3.141592653589793), grid=(24, 24), color="white", back_color="red",
                               opacity=0.5, back_opacity=0.0, shade="none", **SMALL)
    assert tuple(clear_back.color[18, 24]) == (255, 255, 255)


def test_lines_are_opaque_and_in_the_same_depth_order():
    args = dict(style="surface+lines", lines=(8, 8), color="#3060c0", elevation=50, **SMALL)
    opaque = surfcli.plot("exp(-(x^2+y^2)/4)*3", **args)
    clear = surfcli.plot("exp(-(x^2+y^2)/4)*3", opacity=0.4, **args)
    # lines hidden behind the opaque surface show through the transparent one, darker than it
    dark_opaque = (opaque.color.sum(axis=2) < 200).sum()
    dark_clear = (clear.color.sum(axis=2) < 200).sum()
    assert dark_clear > dark_opaque
    # a line in front of the surface is drawn as it is: the line colour
    assert (clear.color == 0).all(axis=2).any()


def test_painter_blends_in_its_order_and_differs_where_surfaces_cross():
    exact = surfcli.param("u", "v", "u*v", u=(-1, 1), v=(-1, 1), grid=(6, 6), opacity=0.5, color="red",
                          back_color="blue", **SMALL)
    painter = surfcli.param("u", "v", "u*v", u=(-1, 1), v=(-1, 1), grid=(6, 6), opacity=0.5, color="red",
                            back_color="blue", hidden="painter", **SMALL)
    assert exact.stats["listed_fragments"] > 0 and painter.stats["listed_fragments"] > 0
    pts = np.array([[-1, -1, -0.5], [1, -1, 0.5], [0, 1.2, 0], [-1, -1, 0.5], [1, -1, -0.5], [0, 1.2, 0.1]])
    crossing = Mesh(pts, np.array([[0, 1, 2], [3, 4, 5]]),
                    materials=(Material("", (1, 0, 0, 0.5), None, "BLEND"), Material("", (0, 0, 1, 0.5), None,
                                                                                       "BLEND")),
                    face_material=np.array([0, 1], dtype=np.int32))
    z = surfcli.render_mesh(crossing, shade="none", ortho=True, elevation=90, azimuth=-90, **SMALL)
    p = surfcli.render_mesh(crossing, shade="none", ortho=True, elevation=90, azimuth=-90, hidden="painter",
                            **SMALL)
    # exact: red in front on one side of the crossing, blue on the other; the painter one order everywhere
    redder = z.color[..., 0].astype(int) - z.color[..., 2]
    assert (redder > 40).any() and (redder < -40).any()
    pr = p.color[..., 0].astype(int) - p.color[..., 2]
    covered = (p.color != 255).any(axis=2) & (z.color != 255).any(axis=2)
    assert not ((pr[covered] > 40).any() and (pr[covered] < -40).any())


# ---------------------------------------------------------------------------
# opacity from files

def test_ply_rgba_vertex_colours_are_blended(tmp_path):
    path = tmp_path / "quad.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                    "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
                    "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
                    "-1 -1 0 255 0 0 128\n1 -1 0 255 0 0 128\n1 1 0 255 0 0 128\n-1 1 0 255 0 0 128\n"
                    "3 0 1 2\n3 0 2 3\n")
    f = surfcli.render_file(path, shade="none", ortho=True, elevation=90, azimuth=-90, up="z", **SMALL)
    # red at 128/255 over white
    a = 128 / 255
    want = np.round(255 * np.array([1.0, 1 - a, 1 - a]))
    assert np.abs(f.color[18, 24].astype(int) - want).max() <= 1
    assert f.stats["listed_fragments"] + f.stats["layered_tiles"] > 0


def test_mtl_dissolve_and_tr(tmp_path):
    obj = "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nusemtl glass\nf 1 2 3\nf 1 3 4\n"
    for line, alpha in (("d 0.25", 0.25), ("Tr 0.75", 0.25), ("Tr 1", 1.0), ("d 0.25\nTr 0.5", 0.25)):
        (tmp_path / "m.mtl").write_text(f"newmtl glass\nKd 0 0 1\n{line}\n")
        (tmp_path / "m.obj").write_text("mtllib m.mtl\n" + obj)
        f = surfcli.render_file(tmp_path / "m.obj", shade="none", ortho=True, elevation=90, azimuth=-90, up="z",
                                **SMALL)
        want = np.round(255 * np.array([1 - alpha, 1 - alpha, 1.0]))
        assert np.abs(f.color[18, 24].astype(int) - want).max() <= 1, line


def _gltf_quad(tmp_path, mode, cutoff=None, factor_alpha=1.0):
    """A GLB quad with a texture whose alpha is 0 on the left half and 255 on the right, red."""
    import trimesh
    from PIL import Image
    img = np.zeros((8, 8, 4), dtype=np.uint8)
    img[..., 0] = 255
    img[:, 4:, 3] = 255
    img[:, :4, 3] = 60
    mat = trimesh.visual.material.PBRMaterial(baseColorTexture=Image.fromarray(img, "RGBA"),
                                              baseColorFactor=[255, 255, 255, int(round(255 * factor_alpha))],
                                              alphaMode=mode, alphaCutoff=cutoff)
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    mesh = trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uv, material=mat))
    path = tmp_path / f"quad-{mode}.glb"
    mesh.export(path)
    return path


def test_gltf_mask_is_a_cut_out_and_blend_uses_the_texture_alpha(tmp_path):
    view = dict(shade="none", ortho=True, elevation=90, azimuth=-90, up="z", texture_filter="nearest", **SMALL)
    mask = surfcli.render_file(_gltf_quad(tmp_path, "MASK", 0.5), **view)
    left, right = mask.color[18, 14], mask.color[18, 34]
    assert tuple(left) == (255, 255, 255)                 # alpha 60/255 < 0.5: cut away
    assert tuple(right) == (255, 0, 0)                    # opaque
    blend = surfcli.render_file(_gltf_quad(tmp_path, "BLEND"), **view)
    a = 60 / 255
    assert np.abs(blend.color[18, 14].astype(int) - np.round(255 * np.array([1, 1 - a, 1 - a]))).max() <= 1
    assert tuple(blend.color[18, 34]) == (255, 0, 0)
    opaque = surfcli.render_file(_gltf_quad(tmp_path, "OPAQUE", factor_alpha=0.5), **view)
    assert tuple(opaque.color[18, 14]) == (255, 0, 0)     # OPAQUE ignores every alpha
    assert opaque.stats.get("listed_fragments", 0) == 0


# ---------------------------------------------------------------------------
# transparent backgrounds

def test_background_none_writes_the_coverage_as_alpha(tmp_path):
    import imageio.v3 as iio
    plain = surfcli.plot("sin(x)*cos(y)", size=(64, 48), aa=3)
    clear = surfcli.plot("sin(x)*cos(y)", size=(64, 48), aa=3, background="none")
    assert clear.color.shape == (48, 64, 4)
    alpha = clear.color[..., 3]
    assert alpha[0, 0] == 0 and alpha[24, 32] == 255
    assert ((alpha > 0) & (alpha < 255)).any()           # partly covered edge pixels
    inside = alpha == 255
    assert np.array_equal(clear.color[inside][:, :3], plain.color[inside])   # the same colours where covered
    # over white, the un-premultiplied colours give back the white-background picture (within rounding)
    over = clear.color[..., :3] * (alpha[..., None] / 255) + 255 * (1 - alpha[..., None] / 255)
    assert np.abs(over - plain.color).max() <= 2
    for ext in ("png", "tif"):
        out = tmp_path / f"a.{ext}"
        clear.save(out)
        assert np.array_equal(iio.imread(out), clear.color)
    res = cli_run("plot", "sin(x)*cos(y)", "--background", "none", "--size", "40x30", "-o", tmp_path / "a.jpg")
    assert res.exit_code == 2 and "no alpha channel" in res.output and not (tmp_path / "a.jpg").exists()
    res = cli_run("plot", "sin(x)*cos(y)", "--background", "none", "--size", "40x30", "-o", tmp_path / "c.png")
    assert res.exit_code == 0 and iio.imread(tmp_path / "c.png").shape == (30, 40, 4)


def test_background_none_with_a_transparent_surface_and_lines(tmp_path):
    f = surfcli.plot("sin(x)*cos(y)", opacity=0.5, background="none", style="surface+lines", **SMALL)
    alpha = f.color[..., 3]
    assert alpha[0, 0] == 0
    # one layer of the surface: alpha 0.5; where it folds over itself, more; lines: 255
    assert (np.abs(alpha.astype(int) - 128) <= 1).any() and (alpha == 255).any()
    wire = surfcli.plot("sin(x)*cos(y)", style="wireframe", background="none", **SMALL)
    assert wire.color[..., 3].max() == 255 and (wire.color[..., 3] == 0).mean() > 0.5


# ---------------------------------------------------------------------------
# memory

def test_a_tile_over_the_budget_is_a_clear_error(tmp_path):
    n = 1200                      # more layers than the layered path takes: lists, a strip of 1 x 16 samples at least
    quads = np.array([[[-1, -1, z], [1, -1, z], [1, 1, z], [-1, 1, z]] for z in np.linspace(-0.5, 0.5, n)])
    pts = quads.reshape(-1, 3)
    faces = np.array([[4 * q, 4 * q + 1, 4 * q + 2] for q in range(n)] + [[4 * q, 4 * q + 2, 4 * q + 3]
                                                                           for q in range(n)], dtype=np.int32)
    mesh = Mesh(pts, faces)
    args = dict(size=(64, 48), aa=1, opacity=0.1, ortho=True, elevation=90, azimuth=-90, shade="none")
    ok = surfcli.render_mesh(mesh, **args)
    assert ok.stats["max_tile_fragments"] % n == 0 and ok.stats["max_tile_fragments"] >= 16 * 32 * n
    with pytest.raises(BudgetError, match="one screen tile of this render has .* transparent fragments in one column of samples"):
        surfcli.render_mesh(mesh, max_memory="1700K", threads=2, **args)
    path = tmp_path / "layers.obj"
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in pts)
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))
    res = cli_run("render", path, "--opacity", "0.1", "--max-memory", "2200K", "--threads", "2", "--size", "64x48", "--aa", "1",
                  "--elevation", "90", "--ortho", "--up", "z", "-o", tmp_path / "x.png")
    assert res.exit_code == 1 and "transparent fragments" in res.output and "Traceback" not in res.output
    assert not (tmp_path / "x.png").exists()


def test_opacity_options_are_checked(tmp_path):
    res = cli_run("plot", "x", "--opacity", "1.5", "-o", tmp_path / "a.png")
    assert res.exit_code == 2 and "between 0 and 1" in res.output
    res = cli_run("plot", "x", "--back-opacity", "nan", "-o", tmp_path / "a.png")
    assert res.exit_code == 2
    with pytest.raises(ValueError, match="opacity"):
        surfcli.plot("x", opacity=-0.1)
    with pytest.raises(ValueError, match="alpha mode"):
        Material("m", (1, 1, 1, 1), alpha_mode="SOMETIMES")
    assert Texture(np.full((2, 2, 4), 255, np.uint8)).has_alpha is False
