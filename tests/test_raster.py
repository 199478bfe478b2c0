"""Conformance tests of the software rasterizer ``surfcli.raster.rasterize``.

The rules are the ones GPU conformance suites check: D3D/GL top-left fill
rule on 8-bit sub-pixel snapped vertices, watertight shared edges, LESS depth
test in submission order, perspective-correct varyings, homogeneous near/far
clipping with a guard band.  Two references live in ``reference.py``: a naive
per-pixel rasterizer (exact coverage for unclipped triangles) and an analytic
homogeneous ray/triangle model (for clipping, w <= 0 and huge triangles).

Tests named ``test_ref_*`` check the references themselves against
hand-computed answers and against each other; they need no kernel.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reference import (
    SUBPIXEL,
    definite_cover,
    homogeneous_hit,
    pixel_centres_ndc,
    pixel_to_ndc,
    rasterize_ref,
    snap,
)

# the clipping tests run twice: through the kernels' float clipper, and with
# every face that needs clipping sent through the exact one (surfcli.exactclip)
CLIPPERS = pytest.mark.parametrize("rasterize", ["float", "exact"], indirect=True)

DEPTH_RTOL = 1e-5
DEPTH_ATOL = 1e-6
VAR_RTOL = 1e-4
VAR_ATOL = 1e-4


# ------------------------------------------------------------------ helpers

def clip_from_pixels(px, py, z_ndc=0.0, w=1.0, width=16, height=16):
    """Clip coordinates whose screen position is exactly (px, py) pixels."""
    px = np.asarray(px, np.float64)
    py = np.asarray(py, np.float64)
    z_ndc = np.broadcast_to(np.asarray(z_ndc, np.float64), px.shape)
    w = np.broadcast_to(np.asarray(w, np.float64), px.shape)
    xn, yn = pixel_to_ndc(px, py, width, height)
    return np.stack([xn * w, yn * w, z_ndc * w, w], axis=1)


def clip_from_fixed(X, Y, z_ndc, w, width, height):
    """Clip coordinates that snap exactly to fixed-point (X, Y)."""
    return clip_from_pixels(np.asarray(X) / SUBPIXEL, np.asarray(Y) / SUBPIXEL,
                            z_ndc, w, width, height)


def perspective(fovy_deg, aspect, near, far):
    f = 1.0 / math.tan(math.radians(fovy_deg) / 2.0)
    return np.array([
        [f / aspect, 0, 0, 0],
        [0, f, 0, 0],
        [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)],
        [0, 0, -1, 0],
    ], np.float64)


def look_at(eye, target, up=(0.0, 1.0, 0.0)):
    eye = np.asarray(eye, np.float64)
    fwd = np.asarray(target, np.float64) - eye
    fwd /= np.linalg.norm(fwd)
    side = np.cross(fwd, up)
    side /= np.linalg.norm(side)
    upv = np.cross(side, fwd)
    V = np.eye(4)
    V[0, :3], V[1, :3], V[2, :3] = side, upv, -fwd
    V[:3, 3] = -V[:3, :3] @ eye
    return V


def to_clip(M, pts):
    pts = np.asarray(pts, np.float64)
    return np.c_[pts, np.ones(len(pts))] @ M.T


def pixel_rays(P, V, width, height):
    """World-space eye and (unnormalised) direction through every pixel centre."""
    sx, sy = pixel_centres_ndc(width, height)
    inv = np.linalg.inv(P @ V)
    def unproject(z):
        h = np.stack([sx, sy, np.full_like(sx, z), np.ones_like(sx)], -1) @ inv.T
        return h[..., :3] / h[..., 3:]
    eye = np.linalg.inv(V)[:3, 3]
    return eye, unproject(0.0) - eye


def ndc_depth(M, pts):
    h = np.concatenate([pts, np.ones(pts.shape[:-1] + (1,))], -1) @ M.T
    return h[..., 2] / h[..., 3]


def run(rasterize, clip, faces, width, height, **kw):
    """Call the kernel and check the output conventions every test relies on."""
    clip = np.ascontiguousarray(clip, np.float64)
    faces = np.ascontiguousarray(np.asarray(faces, np.int32).reshape(-1, 3))
    for key in ("varyings", "varyings_back"):
        if kw.get(key) is not None:
            kw[key] = np.ascontiguousarray(kw[key], np.float32)
    res = rasterize(clip, faces, width, height, **kw)
    m = len(faces)
    K = 0 if kw.get("varyings") is None else kw["varyings"].shape[1]
    assert res.depth.shape == (height, width) and res.depth.dtype == np.float32
    assert res.prim.shape == (height, width) and res.prim.dtype == np.int32
    assert res.varyings.shape == (height, width, K) and res.varyings.dtype == np.float32
    assert not np.isnan(res.depth).any(), "NaN in depth"
    empty = res.prim == -1
    assert np.all(np.isposinf(res.depth[empty])), "empty pixel without +inf depth"
    assert np.all(res.varyings[empty] == 0), "empty pixel with non-zero varyings"
    drawn = res.depth[~empty]
    assert np.all(np.isfinite(drawn)), "drawn pixel with non-finite depth"
    assert np.all((drawn >= -1 - 1e-6) & (drawn <= 1 + 1e-6)), "depth outside [-1, 1]"
    assert np.all((res.prim >= -1) & (res.prim < 2 * m)), "prim out of range"
    assert np.all(np.isfinite(res.varyings)), "non-finite varyings"
    if kw.get("count"):
        assert res.count.shape == (height, width) and res.count.dtype == np.int32
        assert np.all(res.count >= 0)
        assert np.all(res.count[~empty] >= 1), "pixel drawn without a fragment"
        if not kw.get("depth_test", True):
            assert np.all(empty == (res.count == 0))
        assert res.stats["fragments"] == int(res.count.sum())
    else:
        assert res.count is None
    for key in ("triangles", "culled", "clipped", "fragments"):
        assert key in res.stats
    assert res.stats["triangles"] == m
    return res


def describe(clip, faces, W, H, kw, where):
    """A reproduction string for failure messages."""
    idx = list(zip(*np.nonzero(where)))[:8]
    return (f"\nW,H={W},{H} kw={ {k: v for k, v in kw.items() if not isinstance(v, np.ndarray)} }"
            f"\nclip={np.asarray(clip).tolist()}\nfaces={np.asarray(faces).tolist()}"
            f"\nfirst differing (row, col): {idx}")


def assert_matches_ref(res, ref, clip, faces, W, H, kw, check_count=True):
    bad = res.prim != ref.prim
    assert not bad.any(), "prim differs" + describe(clip, faces, W, H, kw, bad) + \
        f"\nkernel prim at those: {res.prim[bad][:8]} ref: {ref.prim[bad][:8]}"
    if check_count:
        bad = res.count != ref.count
        assert not bad.any(), "count differs" + describe(clip, faces, W, H, kw, bad) + \
            f"\nkernel: {res.count[bad][:8]} ref: {ref.count[bad][:8]}"
    drawn = ref.prim >= 0
    np.testing.assert_allclose(res.depth[drawn], ref.depth[drawn], rtol=DEPTH_RTOL, atol=DEPTH_ATOL,
                               err_msg="depth" + describe(clip, faces, W, H, kw, drawn))
    if ref.varyings.shape[2]:
        scale = max(1.0, float(np.abs(ref.varyings).max()))
        np.testing.assert_allclose(res.varyings[drawn], ref.varyings[drawn], rtol=VAR_RTOL,
                                   atol=VAR_ATOL * scale,
                                   err_msg="varyings" + describe(clip, faces, W, H, kw, drawn))


def check_against_ref(rasterize, clip, faces, W, H, **kw):
    kw.setdefault("count", True)
    ref = rasterize_ref(clip, faces, W, H, varyings=kw.get("varyings"),
                        varyings_back=kw.get("varyings_back"), cull=kw.get("cull", "none"),
                        depth_test=kw.get("depth_test", True))
    res = run(rasterize, clip, faces, W, H, **kw)
    assert_matches_ref(res, ref, clip, faces, W, H, kw, check_count=kw["count"])
    return res, ref


def depth_bands(rng, m):
    """Per-face NDC z ranges that never overlap, in a random order, so the
    depth test has no near-ties (which float rounding could decide either way)."""
    order = rng.permutation(m)
    width = 1.8 / m
    lo = -0.9 + order * width
    return lo, 0.8 * width


# ---------------------------------------------------- random scene generator

def random_triangles(rng, W, H, m, kind=None):
    """(m, 3) fixed-point X and Y of random triangles of mixed kinds."""
    kinds = ["tiny", "small", "large", "sliver", "grid", "edge", "degenerate"]
    X = np.zeros((m, 3), np.int64)
    Y = np.zeros((m, 3), np.int64)
    for t in range(m):
        k = kind or kinds[rng.integers(len(kinds))]
        cx = rng.integers(-2 * SUBPIXEL, (W + 2) * SUBPIXEL)
        cy = rng.integers(-2 * SUBPIXEL, (H + 2) * SUBPIXEL)
        if k == "tiny":
            r = rng.integers(1, 2 * SUBPIXEL)
            x, y = cx + rng.integers(-r, r + 1, 3), cy + rng.integers(-r, r + 1, 3)
        elif k == "small":
            r = rng.integers(SUBPIXEL, 8 * SUBPIXEL)
            x, y = cx + rng.integers(-r, r + 1, 3), cy + rng.integers(-r, r + 1, 3)
        elif k == "large":
            x = rng.integers(-W * SUBPIXEL, 2 * W * SUBPIXEL, 3)
            y = rng.integers(-H * SUBPIXEL, 2 * H * SUBPIXEL, 3)
        elif k == "sliver":
            a = np.array([cx, cy])
            d = rng.integers(-20 * SUBPIXEL, 20 * SUBPIXEL, 2)
            b = a + d
            s = rng.uniform(0.1, 0.9)
            c = np.floor(a + s * d).astype(np.int64) + rng.integers(-3, 4, 2)
            x, y = np.array([a[0], b[0], c[0]]), np.array([a[1], b[1], c[1]])
        elif k == "grid":
            # vertices on pixel centres / pixel corners: many samples on edges
            g = SUBPIXEL // 2
            x = (cx // g + rng.integers(-16, 17, 3)) * g
            y = (cy // g + rng.integers(-16, 17, 3)) * g
        elif k == "edge":
            # an axis-aligned or 45-degree edge exactly through pixel centres
            i0, j0 = rng.integers(0, W), rng.integers(0, H)
            d = [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1)][rng.integers(5)]
            n = rng.integers(2, 8)
            p0 = np.array([i0 * SUBPIXEL + 128, j0 * SUBPIXEL + 128])
            p1 = p0 + n * SUBPIXEL * np.array(d) * rng.choice([-1, 1])
            p2 = p0 + rng.integers(-6 * SUBPIXEL, 6 * SUBPIXEL, 2)
            x, y = np.array([p0[0], p1[0], p2[0]]), np.array([p0[1], p1[1], p2[1]])
        else:  # degenerate: exactly collinear or repeated vertex
            d = rng.integers(-8, 9, 2) * rng.integers(1, 64)
            s = rng.integers(0, 4, 3)
            x, y = cx + s * d[0], cy + s * d[1]
        X[t], Y[t] = x, y
    return X, Y


def random_scene(rng, W, H, m, K=2, kind=None, wrange=(0.4, 3.0)):
    X, Y = random_triangles(rng, W, H, m, kind)
    lo, span = depth_bands(rng, m)
    z = lo[:, None] + span * rng.uniform(0, 1, (m, 3))
    w = rng.uniform(*wrange, (m, 3))
    clip = clip_from_fixed(X.ravel(), Y.ravel(), z.ravel(), w.ravel(), W, H)
    faces = np.arange(3 * m, dtype=np.int32).reshape(m, 3)
    var = rng.uniform(-2, 2, (3 * m, K))
    var_b = rng.uniform(-2, 2, (3 * m, K))
    return clip, faces, var, var_b


# ------------------------------------------------- reference self-tests

D3D_A = [(0, 0), (5, 0), (5, 5)]
D3D_B = [(0, 5), (0, 0), (5, 5)]


def orderings(tri):
    """All 6 vertex orders of a triangle: 3 rotations x 2 windings."""
    out = []
    for r in range(3):
        rot = tri[r:] + tri[:r]
        out.append(rot)
        out.append([rot[0], rot[2], rot[1]])
    return out


def test_ref_snapping_exact():
    W, H = 32, 24
    X = np.array([0, 128, 255, 256 * 32, -1000, 9999])
    Y = np.array([0, 128, 1, 256 * 24, 77, -5])
    Xs, Ys, _ = snap(clip_from_fixed(X, Y, 0.0, 1.7, W, H), W, H)
    assert Xs.tolist() == X.tolist() and Ys.tolist() == Y.tolist()


@pytest.mark.parametrize("ia", range(6))
@pytest.mark.parametrize("ib", range(6))
def test_ref_d3d_fill_rule(ia, ib):
    W = H = 8
    a, b = orderings(D3D_A)[ia], orderings(D3D_B)[ib]
    clip = clip_from_pixels([p[0] for p in a + b], [p[1] for p in a + b], width=W, height=H)
    ref_a = rasterize_ref(clip, [[0, 1, 2]], W, H)
    ref_b = rasterize_ref(clip, [[3, 4, 5]], W, H)
    assert ref_a.count.sum() == 15
    assert ref_b.count.sum() == 10
    both = rasterize_ref(clip, [[0, 1, 2], [3, 4, 5]], W, H)
    expect = np.zeros((H, W), np.int32)
    expect[:5, :5] = 1
    assert np.array_equal(both.count, expect)
    # exactly the D3D picture: A is the upper-right half including the diagonal
    jj, ii = np.mgrid[0:H, 0:W]
    assert np.array_equal(ref_a.count == 1, (jj <= ii) & (ii < 5) & (jj < 5))


def test_ref_sampling_and_facing():
    W, H = 16, 8
    # a small counter-clockwise (in NDC) triangle around pixel centre (col 3, row 1)
    px = np.array([3.2, 3.9, 3.5])
    py = np.array([1.8, 1.8, 1.1])        # y down: apex above the base
    clip = clip_from_pixels(px, py, z_ndc=0.5, width=W, height=H)
    ref = rasterize_ref(clip, [[0, 1, 2]], W, H)
    assert ref.count.sum() == 1 and ref.count[1, 3] == 1
    # counter-clockwise in NDC (y up)?  base left->right, apex up: yes -> front
    assert ref.prim[1, 3] == 0
    assert ref.depth[1, 3] == np.float32(0.5)
    ref = rasterize_ref(clip, [[0, 2, 1]], W, H)
    assert ref.prim[1, 3] == 1


def test_ref_matches_analytic_random():
    """The naive reference and the analytic homogeneous model agree (w > 0)."""
    rng = np.random.default_rng(1234)
    W, H = 32, 24
    checked = 0
    for _ in range(60):
        clip, faces, var, _ = random_scene(rng, W, H, 1, K=2, kind=("large", "small")[rng.integers(2)])
        ref = rasterize_ref(clip, faces, W, H, varyings=var)
        cov, definite, depth, bary, back = definite_cover(clip, W, H)
        assert np.array_equal((ref.count == 1)[definite], cov[definite])
        m = definite & cov
        checked += m.sum()
        np.testing.assert_allclose(ref.depth[m], depth[m], rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(ref.varyings[m], (bary @ var)[m], rtol=1e-3, atol=1e-3)
        if m.any():
            assert np.all(ref.prim[m] == int(back))
    assert checked > 1000


def test_ref_watertight_grid():
    W, H = 32, 24
    clip, faces = jittered_grid(np.random.default_rng(5), W, H, 6, 5, jitter=0.3, g=SUBPIXEL // 2)
    ref = rasterize_ref(clip, faces, W, H, depth_test=False)
    assert np.all(ref.count == 1)


# ---------------------------------------------------- kernel: fill rule

@pytest.mark.parametrize("ia", range(6))
@pytest.mark.parametrize("ib", [0, 1, 2, 5])
def test_d3d_fill_rule(rasterize, ia, ib):
    W = H = 8
    a, b = orderings(D3D_A)[ia], orderings(D3D_B)[ib]
    clip = clip_from_pixels([p[0] for p in a + b], [p[1] for p in a + b], width=W, height=H)
    ra = run(rasterize, clip, [[0, 1, 2]], W, H, count=True)
    rb = run(rasterize, clip, [[3, 4, 5]], W, H, count=True)
    assert ra.count.sum() == 15, f"triangle {a} covers {ra.count.sum()} pixels, expected 15\n{ra.count}"
    assert rb.count.sum() == 10, f"triangle {b} covers {rb.count.sum()} pixels, expected 10\n{rb.count}"
    both = run(rasterize, clip, [[0, 1, 2], [3, 4, 5]], W, H, count=True, depth_test=False)
    expect = np.zeros((H, W), np.int32)
    expect[:5, :5] = 1
    assert np.array_equal(both.count, expect), both.count
    check_against_ref(rasterize, clip, [[0, 1, 2], [3, 4, 5]], W, H)


def test_sampling_convention_row0_top(rasterize):
    W, H = 16, 8
    px = np.array([3.2, 3.9, 3.5])
    py = np.array([1.8, 1.8, 1.1])
    clip = clip_from_pixels(px, py, z_ndc=0.5, width=W, height=H)
    res = run(rasterize, clip, [[0, 1, 2]], W, H, count=True)
    assert res.count.sum() == 1 and res.count[1, 3] == 1, res.count
    assert res.prim[1, 3] == 0 and abs(res.depth[1, 3] - 0.5) < 1e-6
    res = run(rasterize, clip, [[0, 2, 1]], W, H)
    assert res.prim[1, 3] == 1
    # a vertex exactly on a pixel centre: the sample belongs to the triangle
    # only if the rule says so -- compare with the reference for all orders
    for tri in orderings([(3.5, 2.5), (7.5, 2.5), (3.5, 6.5)]):
        c = clip_from_pixels([p[0] for p in tri], [p[1] for p in tri], width=W, height=H)
        check_against_ref(rasterize, c, [[0, 1, 2]], W, H)


# ---------------------------------------------------- kernel: random vs reference

@st.composite
def fixed_point_scene(draw):
    W = draw(st.sampled_from([16, 17, 24, 32]))
    H = draw(st.sampled_from([12, 16, 19]))
    m = draw(st.integers(1, 5))
    X, Y, Z, Wc = [], [], [], []
    lo_order = draw(st.permutations(list(range(m))))
    for t in range(m):
        g = draw(st.sampled_from([1, 3, 32, 64, 128, 256]))
        off = draw(st.sampled_from([0, 128]))
        span = draw(st.sampled_from([1, 3, 10, 40]))
        r = max(1, span * SUBPIXEL // g)
        cx = draw(st.integers(-4, W + 4)) * SUBPIXEL + off
        cy = draw(st.integers(-4, H + 4)) * SUBPIXEL + off
        lo = -0.9 + lo_order[t] * 1.8 / m
        for _ in range(3):
            X.append(cx + draw(st.integers(-r, r)) * g)
            Y.append(cy + draw(st.integers(-r, r)) * g)
            Z.append(lo + draw(st.floats(0, 0.8)) * 1.8 / m)
            Wc.append(draw(st.sampled_from([0.5, 1.0, 1.7, 3.0])))
    clip = clip_from_fixed(np.array(X), np.array(Y), np.array(Z), np.array(Wc), W, H)
    faces = np.arange(3 * m, dtype=np.int32).reshape(m, 3)
    var = np.array(draw(st.lists(st.floats(-4, 4, width=32), min_size=6 * m, max_size=6 * m))).reshape(3 * m, 2)
    var_b = var[:, ::-1] + 1.0
    cull = draw(st.sampled_from(["none", "back", "front"]))
    depth_test = draw(st.booleans())
    return clip, faces, W, H, dict(varyings=var, varyings_back=var_b, cull=cull, depth_test=depth_test)


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(fixed_point_scene())
def test_random_vs_reference_hypothesis(rasterize, scene):
    clip, faces, W, H, kw = scene
    check_against_ref(rasterize, clip, faces, W, H, **kw)


@pytest.mark.parametrize("seed", range(40))
def test_random_vs_reference_seeded(rasterize, seed):
    rng = np.random.default_rng(seed)
    W, H = [(64, 48), (37, 29), (16, 16), (128, 96)][seed % 4]
    m = [40, 25, 12, 60][seed % 4]
    clip, faces, var, var_b = random_scene(rng, W, H, m, K=3)
    kw = dict(varyings=var, varyings_back=var_b,
              cull=["none", "back", "front"][seed % 3], depth_test=seed % 5 != 0)
    check_against_ref(rasterize, clip, faces, W, H, **kw)


@pytest.mark.parametrize("kind", ["tiny", "sliver", "large", "grid", "edge"])
def test_random_kind_vs_reference(rasterize, kind):
    rng = np.random.default_rng(hash(kind) % 1000)
    W, H = 32, 24
    for _ in range(8):
        clip, faces, var, var_b = random_scene(rng, W, H, 30, K=1, kind=kind)
        check_against_ref(rasterize, clip, faces, W, H, varyings=var, varyings_back=var_b)


def test_degenerate_draw_nothing(rasterize):
    W, H = 16, 16
    px = [[2.5, 8.5, 14.5], [2.5, 2.5, 9.0], [3.5, 3.5, 3.5], [0.5, 4.5, 8.5],
          [1.0, 5.0, 9.0], [0.0, 16.0, 8.0]]
    py = [[2.5, 8.5, 14.5], [1.5, 1.5, 12.0], [3.5, 3.5, 3.5], [8.5, 8.5, 8.5],
          [15.0, 11.0, 7.0], [0.0, 16.0, 8.0]]
    clip = clip_from_pixels(np.ravel(px), np.ravel(py), z_ndc=0.1, width=W, height=H)
    faces = np.arange(len(clip)).reshape(-1, 3)
    for cull in ("none", "back", "front"):
        res = run(rasterize, clip, faces, W, H, count=True, cull=cull)
        assert res.count.sum() == 0 and np.all(res.prim == -1), res.count
    # slivers one fixed-point unit off the line: whatever the reference says
    Xa, Ya = np.array([128, 256 * 15 + 128]), np.array([128, 256 * 15 + 128])
    for off in (1, -1, 2):
        for mid in (256 * 3 + 128, 256 * 7 + 128, 1000):
            X = np.array([Xa[0], Xa[1], mid + off])
            Y = np.array([Ya[0], Ya[1], mid])
            clip = clip_from_fixed(X, Y, 0.0, 1.0, W, H)
            for f in ([0, 1, 2], [0, 2, 1]):
                check_against_ref(rasterize, clip, [f], W, H)


# ---------------------------------------------------- kernel: watertightness

def jittered_grid(rng, W, H, nx, ny, jitter=0.3, g=1, perspective_w=True, flip=True):
    """A tessellated grid covering more than the screen, interior vertices
    jittered, random diagonals, random windings, random w."""
    xs = np.linspace(-2.0, W + 2.0, nx + 1)
    ys = np.linspace(-2.0, H + 2.0, ny + 1)
    gx, gy = np.meshgrid(xs, ys)
    cw, ch = xs[1] - xs[0], ys[1] - ys[0]
    inner = np.zeros_like(gx, bool)
    inner[1:-1, 1:-1] = True
    gx = gx + inner * rng.uniform(-jitter, jitter, gx.shape) * cw
    gy = gy + inner * rng.uniform(-jitter, jitter, gy.shape) * ch
    X = np.round(gx * SUBPIXEL / g).astype(np.int64) * g
    Y = np.round(gy * SUBPIXEL / g).astype(np.int64) * g
    idx = np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)
    faces = []
    for r in range(ny):
        for c in range(nx):
            a, b, cc, d = idx[r, c], idx[r, c + 1], idx[r + 1, c + 1], idx[r + 1, c]
            tris = [(a, b, cc), (a, cc, d)] if rng.integers(2) else [(a, b, d), (b, cc, d)]
            faces.extend(tris)
    faces = np.array(faces, np.int32)
    Xf, Yf = X.ravel(), Y.ravel()
    area = ((Xf[faces[:, 1]] - Xf[faces[:, 0]]) * (Yf[faces[:, 2]] - Yf[faces[:, 0]])
            - (Yf[faces[:, 1]] - Yf[faces[:, 0]]) * (Xf[faces[:, 2]] - Xf[faces[:, 0]]))
    if not np.all(area > 0):       # rounding to the coarse grid folded a cell: draw again
        return jittered_grid(rng, W, H, nx, ny, jitter, g, perspective_w, flip)
    if flip:
        sw = rng.integers(2, size=len(faces)).astype(bool)
        faces[sw] = faces[sw][:, [0, 2, 1]]
    n = len(Xf)
    w = rng.uniform(0.3, 3.0, n) if perspective_w else np.ones(n)
    clip = clip_from_fixed(Xf, Yf, rng.uniform(-0.9, 0.9, n), w, W, H)
    return clip, faces


@pytest.mark.parametrize("seed", range(12))
def test_watertight_jittered_grid(rasterize, seed):
    rng = np.random.default_rng(100 + seed)
    W, H = [(64, 48), (33, 17), (128, 96)][seed % 3]
    nx, ny = [(7, 5), (11, 9), (23, 17)][seed % 3]
    g = [1, SUBPIXEL // 2, SUBPIXEL, 16][seed % 4]
    clip, faces = jittered_grid(rng, W, H, nx, ny, jitter=0.3, g=g)
    for depth_test in (False, True):
        res = run(rasterize, clip, faces, W, H, count=True, depth_test=depth_test)
        bad = res.count != 1
        assert not bad.any(), "gap/overlap in a tessellated grid" + \
            describe(clip, faces, W, H, dict(depth_test=depth_test), bad) + f"\ncounts {res.count[bad][:8]}"
    check_against_ref(rasterize, clip, faces, W, H, depth_test=False)


def fan(centre, ring, z=0.0, W=32, H=32, closed=True):
    pts = np.vstack([centre, ring])
    n = len(ring)
    faces = [(0, 1 + k, 1 + (k + 1) % n) for k in range(n if closed else n - 1)]
    return clip_from_pixels(pts[:, 0], pts[:, 1], z_ndc=z, width=W, height=H), np.array(faces, np.int32)


@pytest.mark.parametrize("centre", [(16.5, 16.5), (16.0, 16.0), (10.37, 21.81), (0.5, 0.5), (31.5, 16.5)])
@pytest.mark.parametrize("spokes", [3, 8, 16, 61])
def test_watertight_fan_covering_screen(rasterize, centre, spokes):
    W = H = 32
    ang = 2 * np.pi * np.arange(spokes) / spokes + 0.1
    ring = np.c_[16 + 80 * np.cos(ang), 16 + 80 * np.sin(ang)]
    clip, faces = fan(np.array(centre), ring, W=W, H=H)
    res = run(rasterize, clip, faces, W, H, count=True, depth_test=False)
    assert np.all(res.count == 1), (centre, spokes, np.argwhere(res.count != 1)[:8])
    check_against_ref(rasterize, clip, faces, W, H, depth_test=False)


def test_watertight_fan_spokes_through_pixel_centres(rasterize):
    W = H = 32
    c = np.array([15.5, 15.5])                     # a pixel centre
    dirs = np.array([(1, 0), (2, 1), (1, 1), (1, 2), (0, 1), (-1, 2), (-1, 1), (-2, 1),
                     (-1, 0), (-2, -1), (-1, -1), (-1, -2), (0, -1), (1, -2), (1, -1), (2, -1)], float)
    for scale in (6.0, 7.0, 40.0):
        ring = c + scale * dirs / np.abs(dirs).max(axis=1, keepdims=True)
        clip, faces = fan(c, ring, W=W, H=H)
        res = run(rasterize, clip, faces, W, H, count=True, depth_test=False)
        assert res.count.max() == 1, np.argwhere(res.count > 1)[:8]
        assert res.count[15, 15] == 1, "the fan centre on a pixel centre must be covered exactly once"
        if scale == 40.0:
            assert np.all(res.count == 1), np.argwhere(res.count != 1)[:8]
        check_against_ref(rasterize, clip, faces, W, H, depth_test=False)
        # the open fan interior: definitely-inside pixels are covered
        for f in range(len(faces)):
            cov, definite, *_ = definite_cover(clip[faces[f]], W, H)
            assert np.all(res.count[cov & definite] == 1)


SHARED_EDGES = {
    "horizontal": ((2.5, 7.5), (13.5, 7.5), (8.2, 1.3), (7.7, 14.6)),
    "vertical": ((7.5, 1.5), (7.5, 14.5), (1.2, 8.1), (14.3, 7.9)),
    "diagonal": ((2.5, 2.5), (13.5, 13.5), (13.9, 1.1), (1.1, 14.2)),
    "antidiagonal": ((2.5, 13.5), (13.5, 2.5), (1.0, 1.0), (15.0, 15.0)),
    "slope2": ((4.5, 1.5), (10.5, 13.5), (14.8, 3.0), (1.1, 11.0)),
    "slope1/2": ((1.5, 4.5), (13.5, 10.5), (3.0, 14.8), (11.0, 1.1)),
}


@pytest.mark.parametrize("name", sorted(SHARED_EDGES))
def test_shared_edge_through_pixel_centres(rasterize, name):
    W = H = 16
    a, b, c, d = (np.array(p) for p in SHARED_EDGES[name])
    on_edge = []                   # pixel centres strictly inside segment a-b (exact, doubled coords)
    A, B = np.round(2 * a).astype(int), np.round(2 * b).astype(int)
    for j in range(H):
        for i in range(W):
            p = np.array([2 * i + 1, 2 * j + 1])
            ab, ap = B - A, p - A
            if ab[0] * ap[1] - ab[1] * ap[0] == 0 and 0 < ab @ ap < ab @ ab:
                on_edge.append((j, i))
    assert len(on_edge) >= 4, "test bug: the edge should pass through pixel centres"
    pts = np.array([a, b, c, d])
    clip = clip_from_pixels(pts[:, 0], pts[:, 1], z_ndc=[0.1, 0.2, 0.3, 0.4], width=W, height=H)
    for t1 in orderings([0, 1, 2]):
        for t2 in orderings([1, 0, 3])[::2] + orderings([0, 1, 3])[1:2]:
            faces = np.array([t1, t2], np.int32)
            res = run(rasterize, clip, faces, W, H, count=True, depth_test=False)
            assert res.count.max() <= 1, (name, faces.tolist(), np.argwhere(res.count > 1))
            for rc in on_edge:
                assert res.count[rc] == 1, f"{name}: pixel (row, col) {rc} on the shared edge " \
                    f"covered {res.count[rc]} times, faces={faces.tolist()}"
            check_against_ref(rasterize, clip, faces, W, H, depth_test=False)


def icosphere(subdiv=2):
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
         (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5),
         (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(subdiv):
        cache, nf = {}, []
        def mid(i, j):
            key = (min(i, j), max(i, j))
            if key not in cache:
                p = verts[i] + verts[j]
                verts.append(p / np.linalg.norm(p))
                cache[key] = len(verts) - 1
            return cache[key]
        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        f = nf
    V = np.array(verts)
    F = np.array(f, np.int32)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    out = np.einsum("ij,ij->i", n, V[F].mean(axis=1)) < 0
    F[out] = F[out][:, [0, 2, 1]]          # counter-clockwise seen from outside
    return V, F


@pytest.mark.parametrize("case", ["centred", "offscreen", "closeup"])
def test_watertight_closed_mesh(rasterize, case):
    W, H = 64, 48
    V, F = icosphere(3 if case == "closeup" else 2)
    centre, radius = {"centred": ((0.1, -0.05, -4.0), 1.3),
                      "offscreen": ((1.9, 0.8, -3.5), 1.0),
                      "closeup": ((0.0, 0.0, -1.6), 1.0)}[case]
    P = perspective(60, W / H, 0.1, 50)
    M = P @ look_at((0.2, 0.1, 0.0), (0.1, 0.0, -1.0))
    clip = to_clip(M, V * radius + centre)
    assert np.all(clip[:, 3] > 0) and np.all(np.abs(clip[:, 2]) < clip[:, 3])
    both = run(rasterize, clip, F, W, H, count=True, depth_test=False)
    front = run(rasterize, clip, F, W, H, count=True, depth_test=False, cull="back")
    back = run(rasterize, clip, F, W, H, count=True, depth_test=False, cull="front")
    covered = both.count > 0
    assert covered.sum() > 100
    assert np.all(both.count[covered] == 2), np.argwhere(covered & (both.count != 2))[:8]
    assert np.array_equal(front.count, covered.astype(np.int32)), np.argwhere(front.count != covered)[:8]
    assert np.array_equal(back.count, covered.astype(np.int32)), np.argwhere(back.count != covered)[:8]
    assert np.all(front.prim[covered] % 2 == 0) and np.all(back.prim[covered] % 2 == 1)
    ref = rasterize_ref(clip, F, W, H, cull="back", depth_test=False)
    assert np.array_equal(front.count, ref.count)
    assert np.array_equal(front.prim, ref.prim)
    # with the depth test the visible (front) surface wins and matches the reference
    dt = run(rasterize, clip, F, W, H, count=True, cull="back")
    assert np.array_equal(dt.prim, ref.prim)
    np.testing.assert_allclose(dt.depth[covered], ref.depth[covered], rtol=DEPTH_RTOL, atol=DEPTH_ATOL)


# ---------------------------------------------------- kernel: perspective

def test_perspective_correct_floor(rasterize):
    """A floor quad receding to z = -24 with the world (x, z) as varyings."""
    W, H = 96, 64
    P = perspective(90, W / H, 0.1, 100)
    ty = math.tan(math.radians(45))
    tx = ty * W / H
    # quad corners at exact fixed-point screen positions on the plane y = -1
    corners_px = np.array([(-16.0, H + 8.0), (W + 16.0, H + 8.0), (W / 2 + 20.25, H / 2 + 3.0),
                           (W / 2 - 20.75, H / 2 + 3.0)])
    xn, yn = pixel_to_ndc(corners_px[:, 0], corners_px[:, 1], W, H)
    t = -1.0 / (yn * ty)                               # ray (xn tx, yn ty, -1) t hits y = -1
    world = np.c_[xn * tx * t, -np.ones(4), -t]
    clip = to_clip(P, world)
    Xs, Ys, _ = snap(clip, W, H)
    assert np.array_equal(Xs, np.round(corners_px[:, 0] * SUBPIXEL))
    var = world[:, [0, 2]]
    faces = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    res = run(rasterize, clip, faces, W, H, varyings=var, count=True)

    sx, sy = pixel_centres_ndc(W, H)
    covered = np.zeros((H, W), bool)
    definite = np.ones((H, W), bool)
    for f in faces:
        c, d, *_ = definite_cover(clip[f], W, H)
        covered |= c & d
        definite &= d
    definite |= covered
    assert np.array_equal(res.prim[definite] >= 0, covered[definite])
    with np.errstate(divide="ignore"):
        th = np.where(sy < 0, -1.0 / (sy * ty), np.nan)
    analytic = np.stack([sx * tx * th, -th], -1)          # world (x, z) where the ray hits
    m = covered
    assert m.sum() > 1000
    np.testing.assert_allclose(res.varyings[m], analytic[m], rtol=2e-5, atol=1e-4,
                               err_msg="varyings are not perspective-correct")
    hit = np.stack([analytic[..., 0], -np.ones_like(sx), analytic[..., 1]], -1)
    np.testing.assert_allclose(res.depth[m], ndc_depth(P, hit)[m], rtol=DEPTH_RTOL, atol=DEPTH_ATOL)
    # the reference agrees, and screen-linear interpolation would be far off
    ref = rasterize_ref(clip, faces, W, H, varyings=var)
    np.testing.assert_allclose(ref.varyings[m], analytic[m], rtol=1e-5, atol=1e-4)
    lin = rasterize_ref(clip, faces, W, H, varyings=var, perspective=False)
    assert np.abs(lin.varyings[m] - analytic[m]).max() > 1.0
    assert np.abs(res.varyings[m] - lin.varyings[m]).max() > 1.0


# ---------------------------------------------------- kernel: clipping

def compare_analytic(res, clip, faces, var, W, H, face_ids=None, delta=0.02, min_checked=1):
    """Each face alone must match the analytic homogeneous model wherever
    that model is unambiguous; ``res`` is a render with depth_test=False of
    non-overlapping faces (or a single one)."""
    checked = 0
    union = np.zeros((H, W), bool)
    for f, tri in enumerate(faces):
        fid = f if face_ids is None else face_ids[f]
        cov, definite, depth, bary, back = definite_cover(clip[tri], W, H, delta)
        m = cov & definite
        union |= m
        bad = m & (res.prim != 2 * fid + int(back))
        assert not bad.any(), f"face {fid} (back={back}) missing/wrong prim at {np.argwhere(bad)[:8].tolist()}" \
            f", got prim {res.prim[bad][:8]}\nclip={clip[tri].tolist()}"
        if var is not None:
            expect = bary @ var[tri]
            # a local tolerance: how much the answer moves over 1/64 pixel
            tol = VAR_ATOL * max(1.0, float(np.abs(var).max()))
            for ox, oy in ((1, 0), (0, 1), (-1, 0), (0, -1)):
                sx, sy = pixel_centres_ndc(W, H)
                c2, d2, b2, _ = homogeneous_hit(clip[tri], sx + ox * 2 / (64 * W), sy + oy * 2 / (64 * H))
                e2 = b2 @ var[tri]
                tol = np.maximum(tol, np.where(c2[..., None], np.abs(e2 - expect), 0))
            err = np.abs(res.varyings - expect)
            bad = m[..., None] & (err > tol + VAR_RTOL * np.abs(expect))
            assert not bad.any(), f"face {fid}: varyings off at {np.argwhere(bad)[:8].tolist()}: " \
                f"got {res.varyings[bad][:8]} expected {expect[bad][:8]}\nclip={clip[tri].tolist()}"
        with np.errstate(invalid="ignore"):
            err = np.abs(res.depth - depth)
        dtol = DEPTH_ATOL + DEPTH_RTOL * np.abs(depth)
        for ox, oy in ((1, 0), (0, 1), (-1, 0), (0, -1)):
            sx, sy = pixel_centres_ndc(W, H)
            c2, d2, _, _ = homogeneous_hit(clip[tri], sx + ox * 2 / (64 * W), sy + oy * 2 / (64 * H))
            with np.errstate(invalid="ignore"):
                dtol = dtol + np.where(c2, np.abs(d2 - depth), 0)
        bad = m & (err > dtol)
        assert not bad.any(), f"face {fid}: depth off at {np.argwhere(bad)[:8].tolist()}: " \
            f"got {res.depth[bad][:8]} expected {depth[bad][:8]}\nclip={clip[tri].tolist()}"
        checked += m.sum()
        # definitely outside every face -> nothing drawn (checked below via union)
        outside = definite & ~cov
        if len(faces) == 1:
            bad = outside & (res.prim != -1)
            assert not bad.any(), f"face {fid} drawn where it is not visible: {np.argwhere(bad)[:8].tolist()}" \
                f"\nclip={clip[tri].tolist()}"
    assert checked >= min_checked
    return union


@CLIPPERS
def test_near_plane_crossing_triangle_is_clipped(rasterize):
    W, H = 64, 48
    P = perspective(70, W / H, 0.5, 20)
    tri = np.array([(-1.5, -1.0, -3.0), (1.5, -0.8, -3.0), (0.2, 0.9, 1.0)])   # apex behind the eye
    dummy = np.array([(-40, -9, -10), (-39.9, -9, -10), (-40, -8.9, -10)])        # face 0, off to the side
    clip = to_clip(P, np.vstack([dummy, tri]))
    assert clip[5, 3] < 0
    faces = np.array([[0, 1, 2], [3, 4, 5]], np.int32)
    var = np.vstack([np.zeros((3, 3)), np.eye(3)])
    for order in ([3, 4, 5], [3, 5, 4], [5, 3, 4]):
        faces[1] = order
        res = run(rasterize, clip, faces, W, H, varyings=var, count=True, depth_test=False)
        assert res.count.max() == 1, "clipped polygon overlaps itself"
        assert res.stats["clipped"] >= 1
        drawn = compare_analytic(res, clip, faces[1:], var, W, H, face_ids=[1], min_checked=300)
        assert drawn.sum() > 300
        assert np.all(res.prim[res.prim >= 0] // 2 == 1), "clipped pieces must keep their face index"
        # and the visible part reaches the near plane: some depths near -1
        assert res.depth[res.prim >= 0].min() < -0.9


@CLIPPERS
def test_far_plane_crossing_triangle_is_clipped(rasterize):
    W, H = 48, 32
    P = perspective(60, W / H, 0.5, 10)
    tri = np.array([(-2.0, -1.0, -3.0), (2.0, -1.0, -3.0), (0.0, 1.0, -25.0)])
    clip = to_clip(P, tri)
    assert clip[2, 2] > clip[2, 3]
    var = np.eye(3)
    res = run(rasterize, clip, [[0, 1, 2]], W, H, varyings=var, count=True)
    assert res.count.max() == 1
    compare_analytic(res, clip, np.array([[0, 1, 2]]), var, W, H, min_checked=100)
    assert res.depth[res.prim >= 0].max() > 0.9


@CLIPPERS
def test_fully_behind_camera_draws_nothing(rasterize):
    W, H = 32, 32
    P = perspective(90, 1.0, 0.1, 10)
    tris = [
        [(-1, -1, 2), (1, -1, 2), (0, 1, 2)],          # behind: projects onto the screen if not clipped
        [(-50, -50, 1), (50, -50, 1), (0, 50, 1)],     # behind, "external" triangle covering everything
        [(-1, -1, 0.05), (1, -1, 0.05), (0, 1, 0.05)], # between eye and... behind the eye, tiny z
        [(-1, -1, -0.05), (1, -1, -0.05), (0, 1, -0.05)],  # in front of the eye but before near
    ]
    for t in tris:
        for order in ([0, 1, 2], [0, 2, 1]):
            clip = to_clip(P, np.array(t, float))
            res = run(rasterize, clip, [order], W, H, count=True)
            assert res.count.sum() == 0, f"triangle {t} (not visible) drew {res.count.sum()} fragments"


def box_mesh(lo=-1.0, hi=1.0):
    verts, faces = [], []
    for axis in range(3):
        for s in (-1.0, 1.0):
            n = np.zeros(3); n[axis] = s
            u = np.zeros(3); u[(axis + 1) % 3] = 1
            v = np.cross(n, u)
            c = np.full(3, (lo + hi) / 2) + n * (hi - lo) / 2
            half = (hi - lo) / 2
            base = len(verts)
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                verts.append(c + half * (du * u + dv * v))
            faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    V, F = np.array(verts), np.array(faces, np.int32)
    nrm = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    out = V[F].mean(axis=1) - (lo + hi) / 2
    assert np.all(np.einsum("ij,ij->i", nrm, out) > 0), "test bug: box faces not outward CCW"
    return V, F


@CLIPPERS
@pytest.mark.parametrize("case", ["centred-square", "offcentre", "wide"])
def test_camera_inside_cube(rasterize, case):
    if case == "centred-square":
        W, H, fov, eye, target = 48, 48, 90, (0, 0, 0), (0, 0, -1)
    elif case == "offcentre":
        W, H, fov, eye, target = 64, 40, 70, (0.3, -0.2, 0.1), (1.0, 0.5, -1.0)
    else:
        W, H, fov, eye, target = 40, 40, 120, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)
    V, F = box_mesh()
    P = perspective(fov, W / H, 0.1, 10)
    Vw = look_at(eye, target)
    M = P @ Vw
    clip = to_clip(M, V)
    assert (clip[:, 3] < 0).any(), "test bug: some cube corners must be behind the eye"
    for depth_test in (True, False):
        res = run(rasterize, clip, F, W, H, varyings=V, count=True, depth_test=depth_test)
        bad = res.count != 1
        assert not bad.any(), f"{case}: every pixel must be covered exactly once, " \
            f"count!=1 at {np.argwhere(bad)[:8].tolist()} counts {res.count[bad][:8]}"
        assert np.all(res.prim % 2 == 1), "the inside of an outward-CCW cube is back-facing"
    e, d = pixel_rays(P, Vw, W, H)
    with np.errstate(divide="ignore"):
        tt = np.where(d > 0, (1.0 - e) / d, np.where(d < 0, (-1.0 - e) / d, np.inf)).min(axis=-1)
    hit = e + tt[..., None] * d
    np.testing.assert_allclose(res.varyings, hit, atol=3e-3,
                               err_msg=f"{case}: varying is not the ray/cube hit point")
    np.testing.assert_allclose(res.depth, ndc_depth(M, hit), rtol=DEPTH_RTOL, atol=1e-4,
                               err_msg=f"{case}: depth is not the ray/cube hit")


@CLIPPERS
@pytest.mark.parametrize("seed", range(30))
def test_random_w_nonpositive_vs_analytic(rasterize, seed):
    """Random eye-space triangles, many with vertices behind the eye or beyond far."""
    rng = np.random.default_rng(700 + seed)
    W, H = 40, 30
    P = perspective(75, W / H, 0.3, 6.0)
    tri = np.c_[rng.uniform(-3, 3, (3, 2)), rng.uniform(-7, 2, 3)]
    if seed % 3 == 0:
        tri[0, 2] = rng.uniform(0.0, 1.5)        # surely one vertex behind the eye
    clip = to_clip(P, tri)
    var = rng.uniform(-1, 1, (3, 2))
    for order in ([0, 1, 2], [1, 0, 2]):
        res = run(rasterize, clip, [order], W, H, varyings=var, count=True, depth_test=False)
        assert res.count.max() <= 1, f"clipped polygon overlaps itself: clip={clip.tolist()}"
        drawn = res.prim >= 0
        if drawn.any():
            lo, hi = var.min(axis=0) - 1e-4, var.max(axis=0) + 1e-4
            v = res.varyings[drawn]
            assert np.all((v >= lo) & (v <= hi)), "varyings outside the convex hull of the vertices"
        compare_analytic(res, clip, np.array([order]), var, W, H, min_checked=0)


@CLIPPERS
def test_vertex_at_eye_w_zero(rasterize):
    W, H = 32, 32
    P = perspective(90, 1.0, 0.1, 10)
    pts = np.array([(0.0, 0.0, 0.0), (-1.0, -1.0, -2.0), (1.5, -0.5, -2.0), (0.3, 1.2, -3.0)])
    clip = to_clip(P, pts)
    assert clip[0, 3] == 0
    var = np.array([(1.0, 0.0), (0.0, 1.0), (0.5, 0.5), (0.2, 0.1)])
    faces = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1]], np.int32)
    res = run(rasterize, clip, faces, W, H, varyings=var, count=True, depth_test=False)
    # every face has a vertex at the eye, so its plane passes through the eye:
    # seen edge-on, it covers (almost) nothing
    assert res.count.max() <= 1
    compare_analytic(res, clip, faces, var, W, H, min_checked=0)
    # vertices with w = 0 away from the eye (in the eye plane): a real, visible clipped face
    pts = np.array([(1.0, 0.5, 0.0), (-1.0, -1.0, -2.0), (1.5, -0.5, -2.5), (-2.0, 1.0, 0.0)])
    clip = to_clip(P, pts)
    assert clip[0, 3] == 0 and clip[3, 3] == 0
    for f in ([[0, 1, 2]], [[0, 2, 1]], [[3, 1, 2]], [[0, 3, 1]]):
        res = run(rasterize, clip, f, W, H, varyings=var, count=True, depth_test=False)
        assert res.count.max() <= 1
        compare_analytic(res, clip, np.array(f), var, W, H, min_checked=40)
    # degenerate homogeneous vertices: all-zero, w = 0 with z > 0, w = 0 off the axis
    odd = np.array([(0, 0, 0, 0), (1, 1, 1, 0), (1, -1, -1, 0), (0.5, 0.2, 0.1, 1.0), (-0.5, 0.2, 0.1, 1.0)])
    for f in ([0, 3, 4], [1, 3, 4], [2, 3, 4], [0, 1, 2], [1, 2, 3]):
        res = run(rasterize, odd, [f], W, H, count=True)
        compare_analytic(res, odd, np.array([f]), None, W, H, min_checked=0)


@CLIPPERS
def test_nonfinite_clip_coordinates_do_not_crash(rasterize):
    W, H = 24, 16
    good = clip_from_pixels([2.0, 20.0, 10.0], [2.0, 3.0, 14.0], z_ndc=0.3, width=W, height=H)
    bad_values = [np.nan, np.inf, -np.inf]
    rows = [good]
    for v in bad_values:
        for comp in range(4):
            r = good.copy()
            r[1, comp] = v
            rows.append(r)
    clip = np.vstack(rows)
    faces = np.arange(len(clip), dtype=np.int32).reshape(-1, 3)
    var = np.tile(np.array([[0.0], [1.0], [2.0]]), (len(faces), 1))
    res = run(rasterize, clip, faces, W, H, varyings=var, count=True)
    ref = rasterize_ref(good, [[0, 1, 2]], W, H, varyings=var[:3])
    # the valid face is drawn first and nothing non-finite may hide it
    assert np.all(res.prim[ref.prim == 0] >= 0)
    # each non-finite face alone: no crash, sane output (checked by run())
    for f in range(1, len(faces)):
        run(rasterize, clip, faces[f:f + 1], W, H, varyings=var, count=True)
        run(rasterize, clip, faces[f:f + 1], W, H, count=True, depth_test=False, threads=2)


HUGE = [1e6, 1e30]


@CLIPPERS
@pytest.mark.parametrize("s", HUGE)
@pytest.mark.parametrize("w", [1.0, 2.5])
@pytest.mark.parametrize("split", [0, 1, 2])
def test_huge_quad_fills_screen(rasterize, s, w, split):
    """Two triangles with corners at (+-s w, +-s w): the shared diagonal is the
    NDC line x = y, which on a square image passes through pixel centres."""
    W, H = 32, 32
    z = 0.25
    quad = np.array([(-s, -s), (s, -s), (s, s), (-s, s)])
    clip = np.c_[quad * w, np.full(4, z * w), np.full(4, w)]
    faces = ([[0, 1, 2], [0, 2, 3]], [[0, 1, 3], [1, 2, 3]], [[2, 1, 0], [3, 2, 0]])[split]
    for depth_test in (False, True):
        res = run(rasterize, clip, faces, W, H, count=True, depth_test=depth_test)
        bad = res.count != 1
        assert not bad.any(), f"s={s} w={w} faces={faces}: {bad.sum()} pixels with count != 1, " \
            f"first {np.argwhere(bad)[:4].tolist()} counts {res.count[bad][:4]}; stats {res.stats}"
        np.testing.assert_allclose(res.depth, z, rtol=1e-6)


@CLIPPERS
@pytest.mark.parametrize("s", HUGE)
@pytest.mark.parametrize("w", [1.0, 2.5])
def test_huge_single_triangle_fills_screen(rasterize, s, w):
    W, H = 24, 16
    z = -0.4
    tri = np.array([(-s, -s), (3 * s, -s), (-s, 3 * s)])
    clip = np.c_[tri * w, np.full(3, z * w), np.full(3, w)]
    var = np.full((3, 2), 0.75)
    res = run(rasterize, clip, [[0, 1, 2]], W, H, varyings=var, count=True)
    assert np.all(res.count == 1) and np.all(res.prim == 0), f"s={s} w={w}: stats {res.stats}"
    np.testing.assert_allclose(res.varyings, 0.75, rtol=1e-6)
    np.testing.assert_allclose(res.depth, z, rtol=1e-6)
    res = run(rasterize, clip, [[0, 2, 1]], W, H, count=True)
    assert np.all(res.count == 1) and np.all(res.prim == 1), f"s={s} w={w}: stats {res.stats}"


@CLIPPERS
@pytest.mark.parametrize("s", HUGE)
def test_huge_triangles_crossing_screen_vs_analytic(rasterize, s):
    W, H = 32, 32
    rng = np.random.default_rng(3 + int(math.log10(s)))
    for _ in range(12):
        tri = rng.uniform(-1, 1, (3, 2)) * s
        tri[rng.integers(3)] = rng.uniform(-1.5, 1.5, 2)   # one vertex near the screen
        w = rng.uniform(0.5, 2.0, 3)
        clip = np.c_[tri * w[:, None], rng.uniform(-0.5, 0.5, 3) * w, w]
        res = run(rasterize, clip, [[0, 1, 2]], W, H, count=True)
        compare_analytic(res, clip, np.array([[0, 1, 2]]), None, W, H, min_checked=0)


@CLIPPERS
@pytest.mark.parametrize("s", [50.0, 500.0, 5000.0])
def test_guard_band_keeps_coverage_exact(rasterize, s):
    """Large (guard-band sized) triangles match the exact reference pixel for pixel."""
    W, H = 32, 32
    rng = np.random.default_rng(int(s))
    for _ in range(8):
        tri = rng.uniform(-1, 1, (3, 2)) * s
        tri[rng.integers(3)] = rng.uniform(-1.5, 1.5, 2)
        clip = np.c_[tri, rng.uniform(-0.5, 0.5, 3), np.ones(3)]
        check_against_ref(rasterize, clip, [[0, 1, 2]], W, H)


# ---------------------------------------------------- kernel: state and modes

def two_facing_scene(W=32, H=24):
    """Non-overlapping triangles: 3 front, 2 back, plus one behind another."""
    tris_px = [
        [(1, 1), (9, 1), (1, 9)],       # y down; (1,1)->(9,1)->(1,9): clockwise on screen
        [(12, 1), (12, 9), (20, 1)],
        [(23, 2), (31, 2), (27, 10)],
        [(1, 12), (1, 22), (10, 17)],
        [(14, 12), (24, 12), (19, 22)],
    ]
    px = np.array([p[0] for t in tris_px for p in t], float) + 0.3
    py = np.array([p[1] for t in tris_px for p in t], float) + 0.2
    clip = clip_from_pixels(px, py, z_ndc=0.0, w=1.5, width=W, height=H)
    faces = np.arange(15, dtype=np.int32).reshape(5, 3)
    return clip, faces


def test_cull_modes_and_back_bit(rasterize):
    W, H = 32, 24
    clip, faces = two_facing_scene(W, H)
    ref = rasterize_ref(clip, faces, W, H)
    back = np.array([(ref.prim == 2 * f + 1).any() for f in range(5)])
    front = np.array([(ref.prim == 2 * f).any() for f in range(5)])
    assert np.all(back ^ front) and back.sum() in (2, 3)
    n_back = int(back.sum())
    for cull in ("none", "back", "front"):
        res, _ = check_against_ref(rasterize, clip, faces, W, H, cull=cull)
        present = {int(p) for p in np.unique(res.prim) if p >= 0}
        if cull == "none":
            assert present == {2 * f + int(back[f]) for f in range(5)}
            assert res.stats["culled"] == 0
        elif cull == "back":
            assert present == {2 * f for f in range(5) if not back[f]}
            assert res.stats["culled"] == n_back
        else:
            assert present == {2 * f + 1 for f in range(5) if back[f]}
            assert res.stats["culled"] == 5 - n_back
        assert res.stats["clipped"] == 0
    # the kernel's facing agrees with the NDC counter-clockwise definition
    for f in range(5):
        x, y = clip[faces[f], 0], clip[faces[f], 1]
        ccw = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0]) > 0
        assert back[f] == (not ccw)


def test_varyings_back_used_for_back_faces(rasterize):
    W, H = 32, 24
    clip, faces = two_facing_scene(W, H)
    rng = np.random.default_rng(9)
    var = rng.uniform(0, 1, (15, 2))
    var_b = rng.uniform(5, 6, (15, 2))
    res, ref = check_against_ref(rasterize, clip, faces, W, H, varyings=var, varyings_back=var_b)
    isback = (res.prim >= 0) & (res.prim % 2 == 1)
    isfront = (res.prim >= 0) & (res.prim % 2 == 0)
    assert isback.any() and isfront.any()
    assert np.all(res.varyings[isback] >= 5 - 1e-4) and np.all(res.varyings[isfront] <= 1 + 1e-4)
    # default: varyings_back = varyings
    res2 = run(rasterize, clip, faces, W, H, varyings=var)
    res3 = run(rasterize, clip, faces, W, H, varyings=var, varyings_back=var)
    assert np.array_equal(res2.varyings, res3.varyings)
    assert np.all(res2.varyings[res2.prim >= 0] <= 1 + 1e-4)
    # K = 0 and None
    res4 = run(rasterize, clip, faces, W, H, varyings=np.zeros((15, 0)))
    res5 = run(rasterize, clip, faces, W, H)
    assert res4.varyings.shape == (H, W, 0) and res5.varyings.shape == (H, W, 0)
    assert np.array_equal(res4.prim, res5.prim) and np.array_equal(res4.prim, ref.prim)


def test_depth_less_tie_first_wins_and_last_wins_without_test(rasterize):
    W, H = 32, 24
    rng = np.random.default_rng(11)
    tri = clip_from_pixels([2.3, 29.1, 12.7], [1.2, 5.5, 22.8], z_ndc=[-0.3, 0.4, 0.1],
                           w=[0.7, 1.9, 1.2], width=W, height=H)
    clip = np.vstack([tri, tri, tri])
    var = rng.uniform(0, 1, (9, 1))
    faces = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8]], np.int32)
    for order in ([0, 1, 2], [1, 2, 0], [0, 2, 1]):
        f = np.array([[a + 3 * k for a in order] for k in range(3)], np.int32)
        res = run(rasterize, clip, f, W, H, varyings=var, count=True)
        drawn = res.prim >= 0
        assert drawn.sum() > 50 and np.all(res.count[drawn] == 3)
        assert np.all(res.prim[drawn] // 2 == 0), "depth tie: the first face must win"
        assert np.allclose(res.varyings[drawn], rasterize_ref(clip, f[:1], W, H, varyings=var).varyings[drawn],
                           rtol=VAR_RTOL, atol=VAR_ATOL)
        res = run(rasterize, clip, f, W, H, varyings=var, count=True, depth_test=False)
        assert np.all(res.prim[drawn] // 2 == 2), "depth_test=False: the last face must win"
    # depth_test=False overwrites even with a farther fragment; LESS keeps the nearer
    near = clip_from_pixels([2.0, 30.0, 16.0], [2.0, 2.0, 22.0], z_ndc=-0.5, width=W, height=H)
    far = clip_from_pixels([2.0, 30.0, 16.0], [2.0, 2.0, 22.0], z_ndc=0.5, width=W, height=H)
    clip = np.vstack([near, far])
    f = np.array([[0, 2, 1], [3, 5, 4]], np.int32)
    res = run(rasterize, clip, f, W, H, count=True)
    drawn = res.prim >= 0
    assert np.all(res.prim[drawn] // 2 == 0) and np.allclose(res.depth[drawn], -0.5, rtol=1e-6)
    res = run(rasterize, clip, f, W, H, count=True, depth_test=False)
    assert np.all(res.prim[drawn] // 2 == 1) and np.allclose(res.depth[drawn], 0.5, rtol=1e-6)
    res = run(rasterize, clip, f[::-1], W, H, count=True)
    assert np.all(res.prim[drawn] // 2 == 1) and np.allclose(res.depth[drawn], -0.5, rtol=1e-6)
    # an exactly equal depth later in face order does not overwrite (LESS, not LEQUAL)
    check_against_ref(rasterize, np.vstack([near, near]), f, W, H, depth_test=True)


def test_threads_identical_large_scene(rasterize):
    W, H = 128, 96
    rng = np.random.default_rng(2024)
    m = 10000
    kinds = rng.choice(["tiny", "small", "sliver", "grid", "edge", "large"], m,
                       p=[0.35, 0.35, 0.1, 0.1, 0.08, 0.02])
    X = np.zeros((m, 3), np.int64)
    Y = np.zeros((m, 3), np.int64)
    for k in np.unique(kinds):
        sel = np.nonzero(kinds == k)[0]
        X[sel], Y[sel] = random_triangles(rng, W, H, len(sel), kind=str(k))
    z = rng.uniform(-0.95, 0.95, (m, 3))
    w = rng.uniform(0.5, 2.0, (m, 3))
    clip = clip_from_fixed(X.ravel(), Y.ravel(), z.ravel(), w.ravel(), W, H)
    faces = np.arange(3 * m, dtype=np.int32).reshape(m, 3)
    faces[5000:5500] = faces[4000:4500]              # exact duplicates: depth ties
    faces[6000:6300] = faces[7000:7300][:, [0, 2, 1]]
    var = rng.uniform(-1, 1, (3 * m, 3))
    out = {}
    for threads in (1, 2, None):
        for depth_test in (True, False):
            out[threads, depth_test] = run(rasterize, clip, faces, W, H, varyings=var, count=True,
                                           depth_test=depth_test, threads=threads)
    for depth_test in (True, False):
        a, b, c = (out[t, depth_test] for t in (1, 2, None))
        for r in (b, c):
            assert np.array_equal(a.prim, r.prim)
            assert np.array_equal(a.depth, r.depth)
            assert np.array_equal(a.varyings, r.varyings)
            assert np.array_equal(a.count, r.count)
    # and the coverage of the big scene is the reference's
    ref = rasterize_ref(clip, faces, W, H, depth_test=False)
    assert np.array_equal(out[2, False].count, ref.count)
    assert np.array_equal(out[2, False].prim, ref.prim)
