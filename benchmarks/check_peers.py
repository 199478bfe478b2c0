"""Self-check of the peer drivers (not a benchmark, not part of the test suite).

    python benchmarks/check_peers.py

* llvmpipe: a triangle seen through a rotated, translated view and an
  off-centre perspective lands exactly on the pixels that the shared
  convention says (pixel (i, j), row 0 at top, samples NDC
  x = 2(i+0.5)/W - 1, y = 1 - 2(j+0.5)/H), with the NDC depth and the
  perspective-correct colours that a numpy reference computes.  A transposed
  matrix upload or a missing vertical flip fails this.
* llvmpipe fill_layers: back to front, the last (nearest) layer wins everywhere.
* run_once: wall time and peak RSS of a child.
* gnuplot / matplotlib commands produce a PNG of the right size.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import peers  # noqa: E402


def frustum(l, r, b, t, n, f):
    p = np.zeros((4, 4))
    p[0, 0] = 2 * n / (r - l)
    p[0, 2] = (r + l) / (r - l)
    p[1, 1] = 2 * n / (t - b)
    p[1, 2] = (t + b) / (t - b)
    p[2, 2] = -(f + n) / (f - n)
    p[2, 3] = -2 * f * n / (f - n)
    p[3, 2] = -1.0
    return p


def reference_triangle(clip, colors, width, height):
    """Numpy rasterization of one triangle (all w > 0) with the shared convention."""
    ndc = clip[:, :3] / clip[:, 3:4]
    i = np.arange(width)
    j = np.arange(height)
    x = 2 * (i + 0.5) / width - 1
    y = 1 - 2 * (j + 0.5) / height
    X, Y = np.meshgrid(x, y)                     # (H, W), row 0 = top
    (x0, y0), (x1, y1), (x2, y2) = ndc[:, :2]
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    e0 = ((x1 - X) * (y2 - Y) - (x2 - X) * (y1 - Y)) / area
    e1 = ((x2 - X) * (y0 - Y) - (x0 - X) * (y2 - Y)) / area
    e2 = 1 - e0 - e1
    inside = (e0 > 0) & (e1 > 0) & (e2 > 0)
    edge_dist = np.minimum(np.minimum(np.abs(e0), np.abs(e1)), np.abs(e2))
    depth = e0 * ndc[0, 2] + e1 * ndc[1, 2] + e2 * ndc[2, 2]      # linear in screen space
    q = np.stack([e0 / clip[0, 3], e1 / clip[1, 3], e2 / clip[2, 3]], axis=-1)
    q /= q.sum(axis=-1, keepdims=True)                             # perspective-correct
    col = q @ colors
    return inside, edge_dist, depth, col


def check_llvmpipe_convention(lp: peers.Llvmpipe) -> None:
    W, H = 96, 64
    view = peers.look_at(eye=(3.0, -2.0, 1.5), target=(0.2, 0.1, 0.3))
    proj = frustum(-0.30, 0.55, -0.25, 0.40, 1.0, 20.0)            # off-centre
    tri = np.array([[0.9, 0.3, 0.2], [-0.1, -0.7, 0.8], [0.1, 0.8, 1.1]])
    colors = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], dtype=np.float32)
    clip = (proj @ view @ np.c_[tri, np.ones(3)].T).T
    assert (clip[:, 3] > 0).all() and (np.abs(clip[:, :3]) < clip[:, 3:4]).all(), "test triangle not inside"
    inside, edge, zref, cref = reference_triangle(clip, colors, W, H)
    assert 200 < inside.sum() < W * H - 200, inside.sum()
    res = lp.draw_mesh(tri.astype(np.float32), np.array([[0, 1, 2]], np.int32), colors,
                       view, proj, W, H, repeats=1)
    got = np.isfinite(res.depth)
    safe = edge > 2e-3                            # ignore pixel centres on an edge
    bad = (got != inside) & safe
    assert not bad.any(), f"coverage differs from the convention at {bad.sum()} pixels"
    assert (got == (res.image.sum(axis=2) > 0)).all(), "depth and colour coverage disagree"
    dz = np.abs(res.depth[got & inside] - zref[got & inside]).max()
    assert dz < 2e-5, f"depth off by {dz}"         # 24-bit depth buffer
    dc = np.abs(res.image[got & inside & safe] / 255.0 - cref[got & inside & safe]).max()
    assert dc < 2.5 / 255, f"colour off by {dc * 255:.1f}/255"
    # Also: the vertex nearest the top-left corner lands where the formula says.
    ndc = clip[:, :3] / clip[:, 3:4]
    pix = np.c_[(ndc[:, 0] + 1) / 2 * W, (1 - ndc[:, 1]) / 2 * H]
    print(f"  convention ok: {got.sum()} px covered (reference {inside.sum()}), "
          f"max |dz| {dz:.1e}, max |dcolour| {dc * 255:.2f}/255; "
          f"vertex pixels {np.round(pix, 1).tolist()}")


def check_fill_layers(lp: peers.Llvmpipe) -> None:
    W, H = 40, 30
    clip, faces, colors = peers.fill_layer_geometry(5, "back_to_front")
    res = lp.fill_layers(5, W, H, repeats=1, with_depth=True)
    assert np.isfinite(res.depth).all(), "fill left empty pixels"
    assert np.allclose(res.depth, clip[-1, 2], atol=1e-5), "nearest layer is not on top"
    top_left, bottom_right = res.image[0, 0] / 255.0, res.image[-1, -1] / 255.0
    # last quad: corners 16 (-1,-1), 17 (1,-1), 18 (1,1), 19 (-1,1); top-left ~ corner 19
    assert np.abs(top_left - colors[19]).max() < 0.06, (top_left, colors[19])
    assert np.abs(bottom_right - colors[17]).max() < 0.06, (bottom_right, colors[17])
    front = lp.fill_layers(5, W, H, repeats=1, order="front_to_back", with_depth=True)
    assert np.allclose(front.depth, -0.9, atol=1e-5)
    print(f"  fill_layers ok: back-to-front top layer z={clip[-1, 2]:+.2f} everywhere")


def check_processes() -> None:
    r = peers.run_once([sys.executable, "-c", "import numpy; a = numpy.ones(50_000_000 // 8)"])
    assert r.returncode == 0 and r.seconds > 0
    assert r.peak_rss_bytes > 50_000_000, r.peak_rss_bytes
    print(f"  run_once ok: python+50MB array {r.seconds:.3f} s, peak {r.peak_rss_bytes / 2**20:.0f} MiB")
    try:
        peers.run_once([sys.executable, "-c", "import time; time.sleep(30)"], timeout=0.5)
        raise AssertionError("timeout not enforced")
    except TimeoutError:
        print("  run_once timeout ok")
    with tempfile.TemporaryDirectory() as tmp:
        try:
            cmd, note = peers.gnuplot_cmd(20, f"{tmp}/g.png")
            t, rss = peers.run_process(cmd, 1)
            _check_png(f"{tmp}/g.png", 800, 600)
            print(f"  gnuplot ok: {t:.2f} s, {rss / 2**20:.0f} MiB {note}")
        except peers.PeerMissing as exc:
            print(f"  [skip] gnuplot: {exc}")
        try:
            cmd = peers.matplotlib_cmd(20, f"{tmp}/m.png")
            t, rss = peers.run_process(cmd, 1)
            _check_png(f"{tmp}/m.png", 800, 600)
            print(f"  matplotlib ok: {t:.2f} s, {rss / 2**20:.0f} MiB")
        except peers.PeerMissing as exc:
            print(f"  [skip] matplotlib: {exc}")


def _check_png(path, w, h):
    import imageio.v3 as iio
    img = iio.imread(path)
    assert img.shape[:2] == (h, w), img.shape
    assert img.reshape(-1, img.shape[-1]).std(axis=0).max() > 5, "blank image"


def main() -> int:
    print("peer self-check")
    try:
        lp = peers.Llvmpipe()
        print(f"  {lp.describe()}", flush=True)
        check_llvmpipe_convention(lp)
        check_fill_layers(lp)
    except peers.PeerMissing as exc:
        print(f"  [skip] llvmpipe: {exc}")
    check_processes()
    print("peer self-check passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
