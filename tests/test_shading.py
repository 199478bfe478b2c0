"""Tests for surfcli.shading, checked against hand-derived formulas of the seed's model."""

import math

import numpy as np
import pytest

from surfcli.shading import (
    DEFAULT_LIGHTS,
    KINDS,
    Light,
    WorldLight,
    apparent_color,
    default_lights,
    light_intensity,
    parse_light,
    resolve_lights,
)

WHITE = np.ones(3)


def wl(kind, intensity, direction=None, position=None, color=(1.0, 1.0, 1.0), min_distance=1e-6):
    """A WorldLight built directly (already in world space)."""
    d = None if direction is None else np.asarray(direction, float) / np.linalg.norm(direction)
    p = None if position is None else np.asarray(position, float)
    return WorldLight(kind, float(intensity), np.asarray(color, float), d, p, min_distance)


def lookat(eye, target, up=(0.0, 0.0, 1.0)):
    """(4, 4) world->eye matrix, OpenGL convention (camera looks down -Z)."""
    eye = np.asarray(eye, float)
    f = np.asarray(target, float) - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    rot = np.stack([r, u, -f])
    view = np.eye(4)
    view[:3, :3] = rot
    view[:3, 3] = -rot @ eye
    return view


def gray(v):
    return np.array([v, v, v], float)


# ---------------------------------------------------------------------------
# directional


def test_plane_directional_at_60_degrees_lights_outer_side_by_half():
    pts = np.array([[0.0, 0.0, 0.0], [5.0, -2.0, 0.0]])
    nrm = np.array([[0.0, 0.0, 1.0]] * 2)
    e = (math.sin(math.radians(60)), 0.0, math.cos(math.radians(60)))
    outer, inner = light_intensity(pts, nrm, [wl("directional", 0.8, e), wl("ambient", 0.1)])
    np.testing.assert_allclose(outer, np.tile(gray(0.8 * 0.5 + 0.1), (2, 1)), atol=1e-12)
    np.testing.assert_allclose(inner, np.tile(gray(0.1), (2, 1)), atol=1e-12)
    assert outer.dtype == np.float64 and inner.dtype == np.float64
    assert outer.shape == (2, 3) and inner.shape == (2, 3)


def test_light_from_below_lights_inner_side():
    pts = np.zeros((1, 3))
    nrm = np.array([[0.0, 0.0, 1.0]])
    e = (0.0, math.sin(math.radians(60)), -math.cos(math.radians(60)))
    outer, inner = light_intensity(pts, nrm, [wl("directional", 0.8, e), wl("ambient", 0.1)])
    np.testing.assert_allclose(inner, [gray(0.8 * 0.5 + 0.1)], atol=1e-12)
    np.testing.assert_allclose(outer, [gray(0.1)], atol=1e-12)


def test_grazing_light_lights_neither_side():
    outer, inner = light_intensity(np.zeros((1, 3)), [[0.0, 0.0, 1.0]], [wl("directional", 1.0, (1, 0, 0))])
    np.testing.assert_array_equal(outer, 0)
    np.testing.assert_array_equal(inner, 0)


def test_unit_sphere_directional_matches_analytic_formula():
    rng = np.random.default_rng(1)
    p = rng.normal(size=(500, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    e = np.array([1.0, -2.0, 2.0]) / 3.0
    i0, amb = 0.7, 0.2
    outer, inner = light_intensity(p, p, [wl("ambient", amb), wl("directional", i0, e)])
    cos = p @ e
    for c in range(3):
        np.testing.assert_allclose(outer[:, c], i0 * np.maximum(cos, 0) + amb, atol=1e-12)
        np.testing.assert_allclose(inner[:, c], i0 * np.maximum(-cos, 0) + amb, atol=1e-12)


# ---------------------------------------------------------------------------
# point


def test_point_light_inverse_square_times_abs_cos():
    c = np.array([1.0, 2.0, 3.0])
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.0], [4.0, -1.0, 0.0], [-3.0, 5.0, 0.0]])
    nrm = np.tile([0.0, 0.0, 1.0], (4, 1))
    i0 = 9.0
    outer, inner = light_intensity(pts, nrm, [wl("point", i0, position=c)])
    for x, o, inn in zip(pts, outer, inner):
        dist = np.linalg.norm(c - x)
        cos = (c - x)[2] / dist
        np.testing.assert_allclose(o, gray(i0 / dist**2 * abs(cos)), rtol=1e-12)
        np.testing.assert_array_equal(inn, 0)
    # the point right under the lamp: distance 3, cos 1 -> 9 / 9 = 1
    np.testing.assert_allclose(outer[1], WHITE, rtol=1e-12)


def test_point_light_below_lights_inner_side_the_side_facing_the_lamp():
    pts = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    nrm = np.tile([0.0, 0.0, 1.0], (2, 1))
    c = np.array([0.0, 0.0, -2.0])
    outer, inner = light_intensity(pts, nrm, [wl("point", 4.0, position=c)])
    np.testing.assert_array_equal(outer, 0)
    np.testing.assert_allclose(inner[0], gray(4.0 / 4.0 * 1.0), rtol=1e-12)
    np.testing.assert_allclose(inner[1], gray(4.0 / 8.0 * (2 / math.sqrt(8))), rtol=1e-12)


def test_point_light_on_surface_stays_finite():
    outer, inner = light_intensity(np.zeros((1, 3)), [[0.0, 0.0, 1.0]], [wl("point", 1.0, position=(0, 0, 0))])
    assert np.isfinite(outer).all() and np.isfinite(inner).all()


# ---------------------------------------------------------------------------
# parallel-point


def test_parallel_point_inverse_square_of_plane_distance_and_dark_behind():
    e = np.array([0.0, 0.0, 1.0])
    p0 = np.array([7.0, -3.0, 4.0])                  # plane z = 4
    zs = np.array([3.0, 2.0, 0.0, -6.0, 4.0, 5.0])    # d = 1, 2, 4, 10, 0 (on plane), -1 (behind)
    pts = np.stack([np.array([1.0, 1.0, 0.0]) * k for k in range(6)])
    pts[:, 2] = zs
    n = np.array([0.0, 0.6, 0.8])                     # cos = 0.8
    nrm = np.tile(n, (6, 1))
    i0 = 2.0
    outer, inner = light_intensity(pts, nrm, [wl("parallel-point", i0, e, p0)])
    expected = np.array([i0 / d**2 * 0.8 for d in (1.0, 2.0, 4.0, 10.0)] + [0.0, 0.0])
    for ch in range(3):
        np.testing.assert_allclose(outer[:, ch], expected, rtol=1e-12)
    np.testing.assert_array_equal(inner, 0)


def test_parallel_point_inner_side_and_oblique_direction():
    e = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    p0 = np.array([3.0, 3.0, 0.0])
    x = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 9.0]])
    nrm = np.tile([-1.0, 0.0, 0.0], (2, 1))          # <e, n> = -1/sqrt2 -> inner side
    outer, inner = light_intensity(x, nrm, [wl("parallel-point", 1.0, e, p0)])
    d = (p0 - x) @ e
    np.testing.assert_allclose(inner[:, 0], 1.0 / d**2 / math.sqrt(2), rtol=1e-12)
    np.testing.assert_array_equal(outer, 0)


def test_parallel_point_clamps_tiny_distance():
    e = (0.0, 0.0, 1.0)
    light = wl("parallel-point", 1.0, e, (0, 0, 1.0), min_distance=1e-3)
    outer, _ = light_intensity([[0.0, 0.0, 1.0 - 1e-9]], [[0.0, 0.0, 1.0]], [light])
    np.testing.assert_allclose(outer, [gray(1e6)], rtol=1e-12)


# ---------------------------------------------------------------------------
# colour, sums, degenerate normals


def test_light_colour_multiplies_per_channel_and_lights_sum():
    lights = [
        wl("ambient", 0.5, color=(0.2, 0.4, 0.6)),
        wl("ambient", 0.5, color=(1.0, 0.0, 0.0)),
        wl("directional", 2.0, (0, 0, 1), color=(0.1, 0.5, 1.0)),
        wl("directional", 1.0, (0, 0, -1), color=(0.0, 1.0, 0.0)),
    ]
    outer, inner = light_intensity(np.zeros((1, 3)), [[0.0, 0.0, 1.0]], lights)
    amb = 0.5 * np.array([0.2, 0.4, 0.6]) + 0.5 * np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(outer[0], amb + 2.0 * np.array([0.1, 0.5, 1.0]), atol=1e-12)
    np.testing.assert_allclose(inner[0], amb + np.array([0.0, 1.0, 0.0]), atol=1e-12)


def test_zero_normals_get_ambient_only():
    lights = [wl("ambient", 0.3), wl("directional", 1.0, (0, 0, 1)),
              wl("point", 5.0, position=(0, 0, 2)), wl("parallel-point", 5.0, (0, 0, 1), (0, 0, 3))]
    outer, inner = light_intensity(np.zeros((2, 3)), np.zeros((2, 3)), lights)
    np.testing.assert_allclose(outer, 0.3)
    np.testing.assert_allclose(inner, 0.3)


def test_no_lights_and_no_points():
    outer, inner = light_intensity(np.zeros((3, 3)), np.tile([0, 0, 1.0], (3, 1)), [])
    assert outer.shape == inner.shape == (3, 3) and not outer.any() and not inner.any()
    outer, inner = light_intensity(np.zeros((0, 3)), np.zeros((0, 3)), [wl("ambient", 1.0)])
    assert outer.shape == (0, 3) and inner.shape == (0, 3)


def test_accepts_float32_inputs():
    outer, _ = light_intensity(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32),
                               [wl("directional", 0.5, (0, 0, 1))])
    assert outer.dtype == np.float64
    np.testing.assert_allclose(outer, [gray(0.5)])


def test_shape_errors():
    with pytest.raises(ValueError):
        light_intensity(np.zeros((3, 2)), np.zeros((3, 2)), [])
    with pytest.raises(ValueError):
        light_intensity(np.zeros((3, 3)), np.zeros((2, 3)), [])


def test_apparent_color_multiplies_and_clamps():
    intensity = np.array([[0.5, 1.0, 2.0], [-1.0, 0.25, 1.0]])
    out = apparent_color(intensity, [0.8, 0.6, 0.9])
    assert out.dtype == np.float32 and out.shape == (2, 3)
    np.testing.assert_allclose(out, [[0.4, 0.6, 1.0], [0.0, 0.15, 0.9]], rtol=1e-6)
    per_vertex = np.array([[1.0, 0.0, 0.5], [0.2, 0.4, 0.6]], np.float32)
    np.testing.assert_allclose(apparent_color(intensity, per_vertex),
                               [[0.5, 0.0, 1.0], [0.0, 0.1, 0.6]], rtol=1e-6)


# ---------------------------------------------------------------------------
# resolution into world space


def test_headlight_in_camera_space_points_from_scene_to_eye():
    eye = np.array([4.0, -3.0, 5.0])
    target = np.array([0.5, 0.5, 0.0])
    view = lookat(eye, target)
    (light,) = resolve_lights([parse_light("directional dir=0,0,1")], view, target, 1.0)
    toward_eye = (eye - target) / np.linalg.norm(eye - target)
    np.testing.assert_allclose(light.direction, toward_eye, atol=1e-12)
    # and it therefore lights the outer side of a face turned to the camera, fully
    outer, inner = light_intensity([target], [toward_eye], [light])
    np.testing.assert_allclose(outer, [WHITE], atol=1e-12)
    np.testing.assert_array_equal(inner, 0)


def test_camera_space_direction_rotates_with_view():
    # camera orbiting: looking at the origin from +X, Z up -> camera +X (right) is world +Y
    view = lookat((10.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    (light,) = resolve_lights([parse_light("directional dir=1,0,0")], view, np.zeros(3), 1.0)
    np.testing.assert_allclose(light.direction, [0.0, 1.0, 0.0], atol=1e-12)
    (light,) = resolve_lights([parse_light("directional dir=0,1,0")], view, np.zeros(3), 1.0)
    np.testing.assert_allclose(light.direction, [0.0, 0.0, 1.0], atol=1e-12)


def test_camera_space_position_uses_inverse_view():
    eye = np.array([4.0, -3.0, 5.0])
    view = lookat(eye, np.zeros(3))
    lights = [parse_light("point pos=0,0,0 i=1"), parse_light("point pos=1,2,-3 i=1")]
    at_eye, other = resolve_lights(lights, view, np.zeros(3), 1.0)
    np.testing.assert_allclose(at_eye.position, eye, atol=1e-12)
    back = view @ np.append(other.position, 1.0)
    np.testing.assert_allclose(back[:3], [1.0, 2.0, -3.0], atol=1e-12)


def test_scaled_view_direction_is_normalised():
    view = lookat((0.0, -5.0, 0.0), np.zeros(3))
    view[:3, :] *= 3.0
    (light,) = resolve_lights([parse_light("directional dir=0,0,1")], view, np.zeros(3), 1.0)
    np.testing.assert_allclose(light.direction, [0.0, -1.0, 0.0], atol=1e-12)


def test_world_space_lights_are_not_transformed():
    view = lookat((4.0, -3.0, 5.0), np.zeros(3))
    lights = [parse_light("directional dir=0,0,2 space=world color=red i=0.5"),
              parse_light("point pos=3,3,5 space=world i=2")]
    d, p = resolve_lights(lights, view, np.zeros(3), 1.0)
    np.testing.assert_allclose(d.direction, [0, 0, 1])
    np.testing.assert_allclose(d.color, [1, 0, 0])
    assert d.intensity == 0.5 and d.kind == "directional" and d.position is None
    np.testing.assert_allclose(p.position, [3, 3, 5])
    assert p.intensity == 2.0 and p.direction is None


def test_automatic_point_intensity_gives_one_at_centre():
    center = np.array([1.0, 1.0, 0.0])
    view = lookat((0.0, -6.0, 3.0), center)
    (light,) = resolve_lights([parse_light("point pos=3,3,5 space=world")], view, center, 2.0)
    assert light.intensity == pytest.approx(np.sum((center - [3, 3, 5]) ** 2))
    e = (light.position - center) / np.linalg.norm(light.position - center)
    outer, _ = light_intensity([center], [e], [light])
    np.testing.assert_allclose(outer, [WHITE], rtol=1e-12)


def test_automatic_parallel_point_plane_and_intensity():
    center = np.array([1.0, -2.0, 0.5])
    radius = 3.0
    view = lookat((5.0, 5.0, 5.0), center)
    (light,) = resolve_lights([parse_light("parallel-point dir=0,1,1 space=world")], view, center, radius)
    e = np.array([0.0, 1.0, 1.0]) / math.sqrt(2)
    np.testing.assert_allclose(light.direction, e)
    np.testing.assert_allclose(light.position, center + 2 * radius * e)
    assert light.intensity == pytest.approx((2 * radius) ** 2)
    # I = 1 at the centre; objects inside the bounding sphere lie at d in [r, 3r]
    outer, _ = light_intensity([center, center + radius * e, center - radius * e], np.tile(e, (3, 1)), [light])
    np.testing.assert_allclose(outer[:, 0], [1.0, 4.0, 4.0 / 9.0], rtol=1e-12)


def test_parallel_point_given_plane_automatic_intensity():
    center = np.zeros(3)
    (light,) = resolve_lights([parse_light("parallel-point dir=0,0,1 at=0,0,4 space=world")],
                              np.eye(4), center, 1.0)
    np.testing.assert_allclose(light.position, [0, 0, 4])
    assert light.intensity == pytest.approx(16.0)
    outer, _ = light_intensity([center], [[0.0, 0.0, 1.0]], [light])
    np.testing.assert_allclose(outer, [WHITE], rtol=1e-12)


def test_automatic_ambient_and_directional_intensity_is_one():
    amb, dirl = resolve_lights([Light("ambient", None), Light("directional", None, direction=(0, 0, 1))],
                               np.eye(4), np.zeros(3), 1.0)
    assert amb.intensity == 1.0 and dirl.intensity == 1.0


def test_resolve_sets_distance_clamp_from_radius():
    (light,) = resolve_lights([parse_light("point pos=0,0,0 space=world")], np.eye(4), np.zeros(3), 5.0)
    assert light.min_distance == pytest.approx(5e-6)
    assert light.intensity == pytest.approx(25.0)   # lamp at the centre: radius^2 fallback
    outer, _ = light_intensity([[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]], [light])
    assert np.isfinite(outer).all()


def test_resolve_rejects_bad_view():
    with pytest.raises(ValueError):
        resolve_lights([], np.eye(3), np.zeros(3), 1.0)


def test_resolved_arrays_are_read_only():
    (light,) = resolve_lights([parse_light("directional dir=0,0,1")], np.eye(4), np.zeros(3), 1.0)
    with pytest.raises(ValueError):
        light.direction[0] = 1.0


# ---------------------------------------------------------------------------
# default rig


def _default_world():
    return resolve_lights(default_lights(), np.eye(4), np.zeros(3), 1.0)


def test_default_lights_shape():
    assert default_lights() == DEFAULT_LIGHTS
    kinds = [lt.kind for lt in DEFAULT_LIGHTS]
    assert kinds.count("ambient") == 1 and kinds.count("directional") == 2
    assert all(lt.space == "camera" for lt in DEFAULT_LIGHTS)
    for lt in DEFAULT_LIGHTS:
        if lt.direction is not None:
            assert np.linalg.norm(lt.direction) == pytest.approx(1.0)
            assert lt.direction[2] > 0            # on the camera's side


def test_default_lights_not_blown_out_and_never_black():
    rng = np.random.default_rng(7)
    n = rng.normal(size=(200_000, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    outer, inner = light_intensity(np.zeros_like(n), n, _default_world())
    assert outer.max() <= 1.05 and inner.max() <= 1.05
    assert outer.min() >= 0.2 and inner.min() >= 0.2
    face_on, _ = light_intensity(np.zeros((1, 3)), [[0.0, 0.0, 1.0]], _default_world())
    assert 0.8 <= face_on[0, 0] <= 1.05
    # visible outer and visible inner sides are lit alike (symmetric rig)
    o2, i2 = light_intensity(np.zeros_like(n), -n, _default_world())
    np.testing.assert_allclose(o2, inner)
    np.testing.assert_allclose(i2, outer)


def test_default_lights_model_a_graph():
    # z = sin(x) cos(y) seen from azimuth -60, elevation 30: the slopes must differ visibly
    az, el = math.radians(-60), math.radians(30)
    eye = 10 * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    view = lookat(eye, np.zeros(3))
    x, y = np.meshgrid(np.linspace(-3, 3, 101), np.linspace(-3, 3, 101))
    nrm = np.stack([-np.cos(x) * np.cos(y), np.sin(x) * np.sin(y), np.ones_like(x)], -1).reshape(-1, 3)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    pts = np.stack([x, y, np.sin(x) * np.cos(y)], -1).reshape(-1, 3)
    outer, _ = light_intensity(pts, nrm, resolve_lights(default_lights(), view, np.zeros(3), 4.3))
    assert outer.min() > 0.3 and outer.max() <= 1.05
    assert outer.max() - outer.min() > 0.4


# ---------------------------------------------------------------------------
# parse_light: accepted forms


def test_parse_examples_from_the_brief():
    a = parse_light("ambient 0.2")
    assert a == Light("ambient", 0.2)
    d = parse_light("directional dir=-1,1,2 intensity=0.7")
    assert d.kind == "directional" and d.intensity == 0.7 and d.space == "camera"
    np.testing.assert_allclose(d.direction, np.array([-1, 1, 2]) / math.sqrt(6))
    p = parse_light("point pos=3,3,5 space=world color=#ffddaa")
    assert p.kind == "point" and p.intensity is None and p.space == "world"
    assert p.position == (3.0, 3.0, 5.0)
    np.testing.assert_allclose(p.color, [1.0, 0xDD / 255, 0xAA / 255])
    pp = parse_light("parallel-point dir=0,0,1 at=0,0,4 space=world")
    assert pp.kind == "parallel-point" and pp.direction == (0.0, 0.0, 1.0)
    assert pp.position == (0.0, 0.0, 4.0) and pp.intensity is None


@pytest.mark.parametrize("text, kind", [
    ("ambient 0.3", "ambient"),
    ("directional 0.3 dir=0,0,1", "directional"),
    ("point pos=1,2,3 0.3", "point"),
    ("parallel-point 0.3 dir=1,0,0", "parallel-point"),
])
def test_bare_number_is_intensity_for_every_kind(text, kind):
    light = parse_light(text)
    assert light.kind == kind and light.intensity == 0.3


def test_parse_aliases_case_and_whitespace():
    assert parse_light("  Ambient   i=0.4 ") == Light("ambient", 0.4)
    assert parse_light("diffuse 0.1").kind == "ambient"
    assert parse_light("parallel dir=0,0,1").kind == "directional"
    assert parse_light("PARALLEL_POINT DIR=0,0,1").kind == "parallel-point"
    light = parse_light("point\tPOS=1,2,3\nSpace=WORLD Color=SkyBlue I=2")
    assert light.space == "world" and light.intensity == 2.0
    np.testing.assert_allclose(light.color, np.array([135, 206, 235]) / 255)


def test_parse_color_forms_inside_light():
    assert parse_light("ambient color=0.2,0.4,0.8").color == (0.2, 0.4, 0.8)
    assert parse_light("ambient color=red").color == (1.0, 0.0, 0.0)
    assert parse_light("ambient color=#f00").color == (1.0, 0.0, 0.0)
    assert parse_light("ambient").intensity is None
    assert parse_light("ambient").color == (1.0, 1.0, 1.0)


def test_parse_intensity_zero_allowed_and_defaults():
    light = parse_light("directional dir=0,3,4 i=0")
    assert light.intensity == 0.0
    assert light.direction == pytest.approx((0.0, 0.6, 0.8))
    assert light.position is None


# ---------------------------------------------------------------------------
# parse_light: errors


@pytest.mark.parametrize("text, item, hint", [
    ("", "", "ambient"),
    ("   ", "", "ambient"),
    ("spot dir=0,0,1", "spot", "parallel-point"),
    ("directional dir=0,0,1 foo=1", "foo=1", "intensity"),
    ("ambient dir=0,0,1", "dir=0,0,1", "not valid"),
    ("ambient space=world", "space=world", "not valid"),
    ("directional dir=0,0,1 pos=1,2,3", "pos=1,2,3", "not valid"),
    ("point pos=1,2,3 dir=0,0,1", "dir=0,0,1", "not valid"),
    ("point pos=1,2,3 at=1,2,3", "at=1,2,3", "not valid"),
    ("ambient intensity=abc", "intensity=abc", "not a number"),
    ("ambient abc", "abc", "key=value"),
    ("ambient i=", "i=", "needs a value"),
    ("directional dir=0,0,0", "dir=0,0,0", "zero direction"),
    ("directional dir=1,x,0", "dir=1,x,0", "not a number"),
    ("directional dir=1,0", "dir=1,0", "X,Y,Z"),
    ("directional dir=nan,0,1", "dir=nan,0,1", "not finite"),
    ("point pos=inf,0,1", "pos=inf,0,1", "not finite"),
    ("ambient intensity=inf", "intensity=inf", "not finite"),
    ("ambient nan", "nan", "not finite"),
    ("ambient intensity=-0.5", "intensity=-0.5", ">= 0"),
    ("ambient -1", "-1", ">= 0"),
    ("directional i=0.5", "directional", "dir="),
    ("parallel-point at=0,0,1", "parallel-point", "dir="),
    ("point i=2", "point", "pos="),
    ("point pos=1,2,3 space=screen", "space=screen", "camera or world"),
    ("ambient color=notacolor", "color=notacolor", "#rrggbb"),
    ("ambient 0.2 i=0.3", "i=0.3", "more than once"),
    ("directional dir=0,0,1 dir=0,1,0", "dir=0,1,0", "more than once"),
])
def test_parse_errors_name_the_bad_item(text, item, hint):
    with pytest.raises(ValueError) as info:
        parse_light(text)
    msg = str(info.value)
    assert "\n" not in msg
    assert repr(text) in msg
    if item:
        assert repr(item) in msg
    assert hint in msg


def test_unknown_kind_lists_all_kinds():
    with pytest.raises(ValueError) as info:
        parse_light("sun 0.5")
    for kind in KINDS:
        assert kind in str(info.value)


def test_key_not_valid_lists_allowed_keys():
    with pytest.raises(ValueError) as info:
        parse_light("point pos=1,2,3 at=0,0,0")
    msg = str(info.value)
    for key in ("intensity", "color", "pos", "space"):
        assert key in msg


def test_light_constructor_validates():
    with pytest.raises(ValueError):
        Light("spot", 1.0)
    with pytest.raises(ValueError):
        Light("ambient", -1.0)
    with pytest.raises(ValueError):
        Light("ambient", 1.0, space="screen")
    with pytest.raises(ValueError):
        Light("directional", 1.0)
    with pytest.raises(ValueError):
        Light("point", 1.0)


# ---------------------------------------------------------------------------
# the kernel fast path against the numpy statement of the model

def test_shade_points_kernel_matches_numpy_reference():
    from surfcli.shading import shade_points
    from surfcli.workers import Workers
    rng = np.random.default_rng(11)
    k = 20000                                            # more than one piece for two threads
    pts = rng.uniform(-2, 2, size=(k, 3))
    nrm = rng.normal(size=(k, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm[:7] = 0.0                                        # zero normals: ambient only
    lights = resolve_lights([
        parse_light("ambient 0.15 color=#ffeecc"),
        parse_light("directional dir=-1,2,3 intensity=0.6 color=0.9,0.8,1"),
        parse_light("point pos=0.5,3,1 intensity=4 space=world color=orange"),
        parse_light("parallel-point dir=0.2,0.1,1 at=0,0,1.5 intensity=2 space=world"),
    ], np.eye(4), np.zeros(3), 3.5)
    front = rng.uniform(0, 1, size=(k, 3))
    back = np.array([0.9, 0.4, 0.1])
    outer, inner = light_intensity(pts, nrm, lights)
    want_f = apparent_color(outer, front)
    want_b = apparent_color(inner, back)
    for threads in (1, 2):
        with Workers(threads) as w:
            got_f, got_b = shade_points(pts, nrm, lights, front, back, w)
        np.testing.assert_allclose(got_f, want_f, atol=2e-6)
        np.testing.assert_allclose(got_b, want_b, atol=2e-6)
    # the test is sharp: the point light alone changes the answer
    o2, _ = light_intensity(pts, nrm, [lt for lt in lights if lt.kind != "point"])
    assert np.abs(apparent_color(o2, front) - want_f).max() > 0.05
