"""Axes, labels, colour bar, key, contours, --aspect and --zrange: through the API and the CLI.

The layout rules under test are stated in surfcli/axes.py and surfcli/overlay.py: tick positions
are the written camera's projections of their world positions, label boxes never overlap and stay
inside the image, the ticks sit on the edges matplotlib's axis3d chooses, the colour bar's pixels
are the map's entries.
"""

import json

import numpy as np
import pytest
from click.testing import CliRunner

import surfcli
from surfcli.camera import Camera
from surfcli.cli import cli

AZIMUTHS = np.arange(-180, 180, 15)          # 24
ELEVATIONS = (-25, 20, 60)


def _project(camera: Camera, world) -> np.ndarray:
    clip = camera.world_to_clip(np.atleast_2d(np.asarray(world, dtype=np.float64)))
    ndc = clip[:, :3] / clip[:, 3:4]
    return np.stack([(ndc[:, 0] + 1) * 0.5 * camera.width, (1 - ndc[:, 1]) * 0.5 * camera.height], axis=1)


def _boxes(record: dict) -> list:
    boxes = [t["bbox"] for t in record["ticks"]]
    boxes += [lab["bbox"] for lab in record.get("labels", [])]
    if "title" in record:
        boxes.append(record["title"]["bbox"])
    if "colorbar" in record:
        boxes += [t["bbox"] for t in record["colorbar"]["ticks"]]
        boxes += [lab["bbox"] for lab in record["colorbar"].get("labels", [])]
    return [b for b in boxes if b is not None]


def _overlap(a, b) -> bool:
    return not (a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1])


@pytest.mark.parametrize("elevation", ELEVATIONS)
def test_ticks_project_to_their_pixels_and_labels_fit(elevation):
    """24 azimuths x 3 elevations: every tick's pixel is its world position through the camera
    (within half a pixel), no two label boxes overlap, and all of them lie inside the image."""
    for azimuth in AZIMUTHS:
        frame = surfcli.plot("sin(x)*cos(y)", size=(400, 300), aa=1, grid=(30, 30), azimuth=float(azimuth),
                             elevation=float(elevation), colormap="viridis", title="A title")
        rec = frame.axes
        assert len(rec["ticks"]) >= 6, (azimuth, elevation)
        assert {t["axis"] for t in rec["ticks"]} == {"x", "y", "z"}, (azimuth, elevation)
        cam = Camera.from_dict(frame.camera.to_dict())            # as --camera-out writes it
        world = np.array([t["world"] for t in rec["ticks"]])
        pix = np.array([t["pixel"] for t in rec["ticks"]])
        assert np.abs(_project(cam, world) - pix).max() <= 0.5
        boxes = _boxes(rec)
        for i, a in enumerate(boxes):
            assert 0 <= a[0] <= a[2] <= 400 and 0 <= a[1] <= a[3] <= 300, (azimuth, elevation, a)
            for b in boxes[:i]:
                assert not _overlap(a, b), (azimuth, elevation, a, b)


def _depth(camera, p):
    v = camera.view
    return -(np.asarray(p) @ v[2, :3] + v[2, 3])


@pytest.mark.parametrize("azimuth", [-150, -60, 30, 120])
def test_tick_edges_follow_matplotlib(azimuth):
    """x ticks on the floor edge at the near y face, y ticks at the near x face, z ticks on the
    vertical edge of the near x face and the far y face (never the farthest corner)."""
    frame = surfcli.plot("x*y/5", size=(320, 240), aa=1, grid=(20, 20), azimuth=azimuth, elevation=30)
    cam = frame.camera
    ticks = frame.axes["ticks"]
    lo = frame.mesh.vertices.min(axis=0)
    hi = frame.mesh.vertices.max(axis=0)
    centre = (lo + hi) / 2

    def near(i):
        a, b = centre.copy(), centre.copy()
        a[i], b[i] = lo[i], hi[i]
        return lo[i] if _depth(cam, a) < _depth(cam, b) else hi[i]

    def far(i):
        return hi[i] if near(i) == lo[i] else lo[i]

    for t in ticks:
        w = np.array(t["world"])
        if t["axis"] == "x":
            assert w[1] == pytest.approx(near(1)) and w[2] == pytest.approx(far(2))
        elif t["axis"] == "y":
            assert w[0] == pytest.approx(near(0)) and w[2] == pytest.approx(far(2))
        else:
            assert w[0] == pytest.approx(near(0)) and w[1] == pytest.approx(far(1))


def test_ticks_are_nice_and_show_data_values():
    """With --aspect box the world is scaled, but the ticks carry the data's values and labels."""
    frame = surfcli.plot("x*y", x=(0, 1000), y=(-1, 1), size=(640, 480), aa=1, grid=(20, 20))
    xs = [t for t in frame.axes["ticks"] if t["axis"] == "x"]
    ys = [t for t in frame.axes["ticks"] if t["axis"] == "y"]
    assert all(0 <= t["value"] <= 1000 for t in xs) and len(xs) >= 3
    steps = np.diff([t["value"] for t in xs])
    assert np.allclose(steps, steps[0])
    mantissa = steps[0] / 10 ** np.floor(np.log10(steps[0]))
    assert min(abs(mantissa - m) for m in (1, 2, 2.5, 5)) < 1e-9
    assert all(-1 <= t["value"] <= 1 for t in ys)
    for t in frame.axes["ticks"]:
        assert "e-" not in t["label"] and "-" not in t["label"]      # the minus is U+2212
    scale = np.array(xs[0]["world"][0]) / xs[0]["value"] if xs[0]["value"] else np.array(xs[1]["world"][0]) / xs[1]["value"]
    assert scale == pytest.approx(4.0 / 1000)


def test_aspect_box_equal_and_proportions():
    box = surfcli.plot("1000*x*y", x=(-1, 1), y=(-1, 1), size=(200, 150), aa=1, grid=(10, 10))
    ext = box.mesh.vertices.max(axis=0) - box.mesh.vertices.min(axis=0)
    assert ext / ext[0] == pytest.approx([1, 1, 0.75])
    with pytest.warns(UserWarning, match="nothing is visible"):    # today's one-pixel line, as asked
        equal = surfcli.plot("1000*x*y", x=(-1, 1), y=(-1, 1), size=(200, 150), aa=1, grid=(10, 10),
                             aspect="equal", axes="none")
    ext = equal.mesh.vertices.max(axis=0) - equal.mesh.vertices.min(axis=0)
    assert ext == pytest.approx([2, 2, 2000])
    custom = surfcli.plot("x+y", size=(200, 150), aa=1, grid=(10, 10), aspect="1,2,0.5")
    ext = custom.mesh.vertices.max(axis=0) - custom.mesh.vertices.min(axis=0)
    assert ext / ext[0] == pytest.approx([1, 2, 0.5])
    # the surface fills the picture at box aspect, not a line of pixels
    drawn = (box.color != 255).any(axis=2).mean()
    assert drawn > 0.2


def test_flat_square_is_not_flat_with_box_aspect():
    frame = surfcli.plot("sin(x/100)*cos(y/100)", x=(0, 1000), y=(0, 1000), size=(320, 240), aa=1, grid=(40, 40),
                         axes="none")
    depth = frame.depth
    rows = np.flatnonzero(np.isfinite(depth).any(axis=1))
    assert rows.max() - rows.min() > 100          # tall on screen: z is scaled up to 3/4 of the box


def test_colorbar_pixels_are_the_map_entries():
    from surfcli.colormaps import table
    frame = surfcli.plot("x*y", size=(400, 300), aa=1, grid=(20, 20), colormap="plasma")
    bar = frame.axes["colorbar"]
    x0, y0, x1, y1 = bar["bbox"]
    assert x1 - x0 >= 6 and y1 - y0 >= 100
    entries = {tuple(c) for c in np.clip(np.floor(table("plasma").astype(np.float64) * 255 + 0.5), 0, 255).astype(int)}
    pixels = frame.color[y0:y1, x0:x1].reshape(-1, 3)
    assert all(tuple(int(v) for v in p) in entries for p in pixels)
    column = frame.color[y0:y1, (x0 + x1) // 2]
    assert len({tuple(c) for c in column}) > 100                  # the whole map, top to bottom
    values = [t["value"] for t in bar["ticks"]]
    assert values == sorted(values) and len(values) >= 3
    ys = [t["pixel"][1] for t in bar["ticks"]]
    assert ys == sorted(ys, reverse=True)                          # larger values higher up


def test_colorbar_defaults_and_errors():
    assert "colorbar" not in surfcli.plot("x", size=(200, 150), aa=1, grid=(5, 5)).axes
    assert "colorbar" in surfcli.plot("x", size=(200, 150), aa=1, grid=(5, 5), colormap="gray").axes
    assert "colorbar" not in surfcli.plot("x", size=(200, 150), aa=1, grid=(5, 5), colormap="gray",
                                          colorbar=False).axes
    with pytest.raises(ValueError, match="colour map"):
        surfcli.plot("x", size=(200, 150), grid=(5, 5), colorbar=True)


def test_panes_are_drawn_behind_the_surface():
    boxed = surfcli.plot("exp(-(x^2+y^2)/8)", size=(320, 240), aa=1, grid=(20, 20))
    panes = surfcli.plot("exp(-(x^2+y^2)/8)", size=(320, 240), aa=1, grid=(20, 20), axes="panes")
    grey = np.all(panes.color == 242, axis=2).sum()               # PANE_COLOR 0.95 -> 242
    assert grey > 1000 and np.all(boxed.color == 242, axis=2).sum() < grey / 10


def test_contours_lie_on_the_surface_and_are_drawn():
    plain = surfcli.plot("x^2+y^2", size=(320, 240), aa=1, grid=(30, 30), axes="none", shade="none",
                         color="white", background="white")
    lined = surfcli.plot("x^2+y^2", size=(320, 240), aa=1, grid=(30, 30), axes="none", shade="none",
                         color="white", background="white", contours=5, contour_color="red")
    red = (lined.color[..., 0] > 150) & (lined.color[..., 1] < 100)
    assert red.sum() > 200 and not ((plain.color[..., 0] > 150) & (plain.color[..., 1] < 100)).any()


def test_contour_levels_count_and_list():
    from surfcli.overlay import contour_levels
    levels = contour_levels(5, 0.0, 50.0)
    assert 3 <= len(levels) <= 7 and np.all((levels > 0) & (levels < 50))
    assert list(contour_levels((1.0, 2.5), 0.0, 50.0)) == [1.0, 2.5]


def test_zrange_cuts_and_the_box_follows():
    frame = surfcli.plot("x^2+y^2", size=(200, 150), aa=1, grid=(21, 21), zrange=(5, 20), aspect="equal")
    used = frame.mesh.vertices[np.unique(frame.mesh.faces)]
    assert used[:, 2].min() >= 5 and used[:, 2].max() <= 20
    assert np.isclose(used[:, 2], 20).sum() > 10 and np.isclose(used[:, 2], 5).sum() > 4
    zs = [t["value"] for t in frame.axes["ticks"] if t["axis"] == "z"]
    assert min(zs) >= 5 and max(zs) <= 20


def test_pole_is_framed_by_its_bulk_with_a_warning():
    with pytest.warns(UserWarning, match="zrange"):
        frame = surfcli.plot("1/(x^2+y^2)", x=(-2, 2), y=(-2, 2), size=(200, 150), aa=1)
    zs = [t["value"] for t in frame.axes["ticks"] if t["axis"] == "z"]
    assert max(zs) < 50
    used = frame.mesh.vertices[np.unique(frame.mesh.faces)]
    assert used[:, 2].max() <= 50 * 0.75 / 4          # world z: the data's at the box scale (z range < 50)


def test_several_surfaces_hide_each_other_and_have_a_key():
    kw = dict(size=(240, 180), aa=1, grid=(30, 30), shade="none", axes="none", aspect="equal")
    both = surfcli.plot(["x", "-x"], **kw)
    assert [e["text"] for e in both.axes["legend"]["entries"]] == ["x", "-x"]
    cam = both.camera
    a = surfcli.render_mesh(surfcli.plot("x", camera=cam, **{k: v for k, v in kw.items() if k != "size"}).mesh,
                            camera=cam, shade="none", color="#1f77b4", aa=1)
    b = surfcli.render_mesh(surfcli.plot("-x", camera=cam, **{k: v for k, v in kw.items() if k != "size"}).mesh,
                            camera=cam, shade="none", color="#ff7f0e", aa=1)
    da, db = a.depth, b.depth
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(da) & np.isfinite(db) & (np.abs(da - db) > 0.05)
    nearer_a = ok & (da < db)
    nearer_b = ok & (db < da)
    assert nearer_a.sum() > 100 and nearer_b.sum() > 100
    assert np.array_equal(both.color[nearer_a], a.color[nearer_a])
    assert np.array_equal(both.color[nearer_b], b.color[nearer_b])


def test_cli_axes_out_and_camera_out(tmp_path):
    out, axes, cam = tmp_path / "p.png", tmp_path / "axes.json", tmp_path / "cam.json"
    r = CliRunner().invoke(cli, ["plot", "sin(x)*cos(y)", "-o", str(out), "--axes-out", str(axes),
                                 "--camera-out", str(cam), "--size", "400x300", "--grid", "20x20",
                                 "--title", "T", "--colormap", "viridis", "--clabel", "value"])
    assert r.exit_code == 0, r.output
    rec = json.loads(axes.read_text())
    camera = Camera.from_json(cam.read_text())
    world = np.array([t["world"] for t in rec["ticks"]])
    assert np.abs(_project(camera, world) - np.array([t["pixel"] for t in rec["ticks"]])).max() <= 0.5
    assert rec["title"]["text"] == "T" and len(rec["title"]["bbox"]) == 4
    assert set(rec["colorbar"]) >= {"bbox", "ticks"}
    for t in rec["ticks"]:
        assert set(t) == {"axis", "value", "label", "world", "pixel", "bbox"}


def test_param_and_render_have_no_axes_by_default():
    frame = surfcli.param("cos(u)", "sin(u)", "v", u=(0, 6.28), v=(0, 1), size=(120, 90), aa=1, grid=(10, 5))
    assert frame.axes is None
    boxed = surfcli.param("cos(u)", "sin(u)", "v", u=(0, 6.28), v=(0, 1), size=(240, 180), aa=1, grid=(10, 5),
                          axes="box")
    assert len(boxed.axes["ticks"]) >= 4


@pytest.mark.parametrize("args, message", [
    (["--contours", "0"], "at least 1"),
    (["--contours", "-3"], "contours"),
    (["--contours", "100000"], "contours"),
    (["--contours", "nan,1"], "contours"),
    (["--colorbar"], "colour map"),
    (["--title", "x" * 100_000], "characters"),
    (["--aspect", "1,2"], "aspect"),
    (["--aspect", "1,0,1"], "aspect"),
    (["--zrange", "3:1"], "zrange"),
    (["--axes", "cube"], "axes"),
])
def test_bad_overlay_options_are_usage_errors(tmp_path, args, message):
    r = CliRunner().invoke(cli, ["plot", "x*y", "-o", str(tmp_path / "p.png"), *args])
    assert r.exit_code == 2, r.output
    assert message in r.output and "Traceback" not in r.output
    assert len(r.output.strip().splitlines()) <= 2
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize("title", ["", "tab\there\x07bell", "中文 и ελληνικά π µ ∞", "w" * 900])
def test_odd_titles_draw(tmp_path, title):
    out, axes = tmp_path / "p.png", tmp_path / "a.json"
    r = CliRunner().invoke(cli, ["plot", "x*y", "-o", str(out), "--size", "300x200", "--grid", "10x10",
                                 "--title", title, "--axes-out", str(axes)])
    assert r.exit_code == 0, r.output
    rec = json.loads(axes.read_text())
    if title:
        x0, y0, x1, y1 = rec["title"]["bbox"]
        assert 0 <= x0 < x1 <= 300 and 0 <= y0 < y1 <= 200
    else:
        assert "title" not in rec


@pytest.mark.parametrize("size", [(60, 40), (160, 120), (2000, 300), (300, 1200)])
def test_small_and_odd_sizes_keep_everything_inside(size):
    frame = surfcli.plot("sin(x)*cos(y)", size=size, aa=1, grid=(15, 15), colormap="viridis", title="Title")
    w, h = size
    for b in _boxes(frame.axes):
        assert 0 <= b[0] <= b[2] <= w and 0 <= b[1] <= b[3] <= h


def test_repeated_color_colours_the_surfaces_in_order(tmp_path):
    axes = tmp_path / "a.json"
    r = CliRunner().invoke(cli, ["plot", "x", "-x", "0.5", "--color", "red", "--color", "#00ff00", "-o",
                                 str(tmp_path / "p.png"), "--size", "300x200", "--grid", "8x8", "--axes-out", str(axes)])
    assert r.exit_code == 0, r.output
    entries = json.loads(axes.read_text())["legend"]["entries"]
    assert [(e["text"], e["color"]) for e in entries] == [("x", "#ff0000"), ("-x", "#00ff00"), ("0.5", "#2ca02c")]


def test_camera_round_trip_keeps_picture_and_layout(tmp_path):
    """--camera-out, then --camera: the same image and the same --axes-out (labels are placed for the camera)."""
    run = CliRunner().invoke
    base = ["plot", "sin(x)*cos(y)", "--size", "320x240", "--grid", "20x20", "--colormap", "viridis"]
    r = run(cli, base + ["-o", str(tmp_path / "a.png"), "--camera-out", str(tmp_path / "c.json"),
                         "--axes-out", str(tmp_path / "a.json")])
    assert r.exit_code == 0, r.output
    r = run(cli, base + ["-o", str(tmp_path / "b.png"), "--camera", str(tmp_path / "c.json"),
                         "--axes-out", str(tmp_path / "b.json")])
    assert r.exit_code == 0, r.output
    import imageio.v3 as iio
    assert np.array_equal(iio.imread(tmp_path / "a.png"), iio.imread(tmp_path / "b.png"))
    assert json.loads((tmp_path / "a.json").read_text()) == json.loads((tmp_path / "b.json").read_text())


def test_render_and_param_take_axes_on_request():
    import trimesh
    mesh = trimesh.creation.icosphere(subdivisions=2)
    frame = surfcli.render_mesh(surfcli.Mesh(mesh.vertices * [2, 1, 1], mesh.faces), size=(320, 240), aa=1,
                                axes="box")
    xs = [t["value"] for t in frame.axes["ticks"] if t["axis"] == "x"]
    assert min(xs) >= -2 and max(xs) <= 2 and len(xs) >= 3          # equal aspect: the data's own box
    assert np.allclose(frame.mesh.vertices.max(axis=0), mesh.vertices.max(axis=0) * [2, 1, 1])


def test_text_on_a_transparent_background_sets_alpha():
    frame = surfcli.plot("x*y", size=(300, 200), aa=1, grid=(8, 8), background="none", title="Title")
    x0, y0, x1, y1 = frame.axes["title"]["bbox"]
    alpha = frame.color[y0:y1, x0:x1, 3]
    assert frame.color.shape[2] == 4 and alpha.max() == 255 and alpha.min() == 0
    assert frame.color[0, 0, 3] == 0


def test_axes_lines_are_depth_tested():
    """Box edges are hidden where the surface lies in front of them and drawn where nothing covers them:
    the floor edges of a white plane at z = 0 in a box from z = -1 to 1, seen from above."""
    frame = surfcli.plot("0*x", size=(320, 240), aa=1, grid=(10, 10), elevation=50, shade="none",
                         color="white", zrange=(-1, 6), xlabel="", ylabel="", zlabel="")
    cam = frame.camera
    world = frame.mesh.vertices
    lo, hi = world.min(axis=0), world.max(axis=0)
    z = [t["world"][2] for t in frame.axes["ticks"] if t["axis"] == "x"][0]             # the floor's world z
    ztop = z + 3.0                                      # --aspect box: the box is 4 x 4 x 3 world units
    others = []                                         # the other edges' projections: vertical and top
    for x in (lo[0], hi[0]):
        for y in (lo[1], hi[1]):
            others.append(_project(cam, [(x, y, z), (x, y, ztop)]))
    for a, b in (((lo[0], lo[1]), (hi[0], lo[1])), ((hi[0], lo[1]), (hi[0], hi[1])),
                 ((hi[0], hi[1]), (lo[0], hi[1])), ((lo[0], hi[1]), (lo[0], lo[1]))):
        others.append(_project(cam, [(a[0], a[1], ztop), (b[0], b[1], ztop)]))

    def near_other(q):
        for a, b in others:
            d = b - a
            u = np.clip(np.dot(q - a, d) / np.dot(d, d), 0, 1)
            if np.hypot(*(a + u * d - q)) < 4:
                return True
        return False

    t = np.linspace(0.02, 0.98, 200)[:, None]
    hidden = shown = 0
    depth = frame.depth
    v = cam.view
    for a, b in (((lo[0], lo[1]), (hi[0], lo[1])), ((hi[0], lo[1]), (hi[0], hi[1])),
                 ((hi[0], hi[1]), (lo[0], hi[1])), ((lo[0], hi[1]), (lo[0], lo[1]))):
        p = np.column_stack([a[0] + t[:, 0] * (b[0] - a[0]), a[1] + t[:, 0] * (b[1] - a[1]), np.full(len(t), z)])
        px = _project(cam, p)
        eye = -(p @ v[2, :3] + v[2, 3])
        for (x, y), d in zip(px, eye):
            i, j = int(x), int(y)
            if not (2 <= i < 318 and 2 <= j < 238) or abs(x - i - 0.5) > 0.3 or abs(y - j - 0.5) > 0.3:
                continue
            if near_other(np.array([x, y])):
                continue
            if np.isfinite(depth[j, i]) and depth[j, i] < d - 0.05:
                hidden += 1
                assert np.all(frame.color[j, i] == 255), (x, y)      # under the white plane: not drawn
            elif not np.isfinite(depth[j, i]):
                shown += 1
                assert frame.color[j, i].max() < 200, (x, y)          # in the open: a dark line
    assert hidden > 5 and shown > 5


def test_offset_and_scale_texts_sit_at_the_axis_ends():
    """An offset range (x near 1e6), a tiny one (y up to 1e-6) and z up to 1e-12: each axis' labels are
    short, and its offset or scale text is drawn, so that label x scale + offset gives the value."""
    frame = surfcli.plot("(x-1e6)*y*1e-6", x=(1e6, 1e6 + 1), y=(0, 1e-6), size=(640, 480), aa=1, grid=(10, 10))
    offsets = {lab["axis"]: lab["text"] for lab in frame.axes["labels"] if lab["kind"] == "offset"}
    assert offsets == {"x": "+1×10⁶", "y": "×10⁻⁶", "z": "×10⁻¹²"}
    factor = {"x": (1.0, 1e6), "y": (1e-6, 0.0), "z": (1e-12, 0.0)}
    for t in frame.axes["ticks"]:
        scale, offset = factor[t["axis"]]
        assert float(t["label"].replace("−", "-")) * scale + offset == pytest.approx(t["value"], rel=1e-9, abs=1e-18)
        assert len(t["label"]) <= 4


def test_panes_image_is_within_the_memory_budget(tmp_path):
    out = tmp_path / "p.png"
    r = CliRunner().invoke(cli, ["plot", "x", "--axes", "panes", "--size", "4000x3000", "--aa", "1", "--grid", "8x8",
                                 "--max-memory", "250M", "-o", str(out)])
    assert r.exit_code == 1 and "panes" in r.output and "budget" in r.output, r.output
    assert not out.exists()
    r = CliRunner().invoke(cli, ["plot", "x", "--axes", "box", "--size", "4000x3000", "--aa", "1", "--grid", "8x8",
                                 "--max-memory", "250M", "-o", str(out)])
    assert r.exit_code == 0, r.output
