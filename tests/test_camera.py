"""Tests for surfcli.camera: matrices against hand-computed values, JSON round trip and errors,
eye depth against the analytic inverse of the projections."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from surfcli.camera import Camera, CameraError, look_at, orthographic, perspective


def apply(m, p):
    """m @ [p, 1] for a (3,) point."""
    return np.asarray(m, float) @ np.append(np.asarray(p, float), 1.0)


def ndc(proj, p_eye):
    c = apply(proj, p_eye)
    return c[:3] / c[3]


# ---------------------------------------------------------------------------
# look_at

def test_look_at_axis_aligned():
    # eye above (1, 2) looking straight down -z with +y up: a pure translation
    v = look_at((1.0, 2.0, 3.0), (1.0, 2.0, 0.0), (0.0, 1.0, 0.0))
    expected = np.array([[1, 0, 0, -1],
                         [0, 1, 0, -2],
                         [0, 0, 1, -3],
                         [0, 0, 0, 1]], dtype=float)
    np.testing.assert_allclose(v, expected, atol=1e-12)


def test_look_at_from_plus_x_z_up():
    # eye on +x looking at the origin, z up: right = +y, up = +z, back (eye +Z) = +x
    v = look_at((5.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    expected = np.array([[0, 1, 0, 0],
                         [0, 0, 1, 0],
                         [1, 0, 0, -5],
                         [0, 0, 0, 1]], dtype=float)
    np.testing.assert_allclose(v, expected, atol=1e-12)


@pytest.mark.parametrize("eye,target,up", [
    ((3.0, -4.0, 2.0), (0.5, 0.25, -1.0), (0.0, 0.0, 1.0)),
    ((-2.0, 7.0, 1.0), (1.0, 1.0, 1.0), (0.0, 1.0, 0.0)),
    ((0.1, 0.2, -9.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
])
def test_look_at_properties(eye, target, up):
    v = look_at(eye, target, up)
    r = v[:3, :3]
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)       # rotation
    assert np.linalg.det(r) == pytest.approx(1.0)                     # right-handed
    np.testing.assert_allclose(v[3], [0, 0, 0, 1])
    np.testing.assert_allclose(apply(v, eye)[:3], 0.0, atol=1e-12)    # eye at the origin
    dist = np.linalg.norm(np.subtract(target, eye))
    np.testing.assert_allclose(apply(v, target)[:3], [0.0, 0.0, -dist], atol=1e-12)  # looks down -Z
    up_eye = r @ np.asarray(up, float)
    assert abs(up_eye[0]) < 1e-12 and up_eye[1] > 0                   # up maps into the +Y half


# ---------------------------------------------------------------------------
# projections

def test_perspective_matrix():
    fov, aspect, n, f = 60.0, 4.0 / 3.0, 0.5, 20.0
    t = 1.0 / math.tan(math.radians(fov) / 2)
    expected = np.array([
        [t / aspect, 0, 0, 0],
        [0, t, 0, 0],
        [0, 0, (f + n) / (n - f), 2 * f * n / (n - f)],
        [0, 0, -1, 0],
    ])
    np.testing.assert_allclose(perspective(fov, aspect, n, f), expected, rtol=1e-12)


def test_perspective_maps_frustum_to_ndc_cube():
    fov, aspect, n, f = 45.0, 2.0, 1.0, 10.0
    p = perspective(fov, aspect, n, f)
    np.testing.assert_allclose(ndc(p, (0.0, 0.0, -n))[2], -1.0, atol=1e-12)   # near -> -1
    np.testing.assert_allclose(ndc(p, (0.0, 0.0, -f))[2], 1.0, atol=1e-12)    # far -> +1
    # the top of the frustum at any depth is NDC y = 1, the right side x = 1
    for d in (n, 3.0, f):
        top = d * math.tan(math.radians(fov) / 2)
        np.testing.assert_allclose(ndc(p, (0.0, top, -d))[1], 1.0, atol=1e-12)
        np.testing.assert_allclose(ndc(p, (top * aspect, 0.0, -d))[0], 1.0, atol=1e-12)
    # clip w is the eye depth
    assert apply(p, (0.3, 0.2, -4.0))[3] == pytest.approx(4.0)


def test_orthographic_matrix():
    hw, hh, n, f = 2.0, 1.5, 0.5, 8.0
    expected = np.array([
        [1 / hw, 0, 0, 0],
        [0, 1 / hh, 0, 0],
        [0, 0, -2 / (f - n), -(f + n) / (f - n)],
        [0, 0, 0, 1],
    ])
    o = orthographic(hw, hh, n, f)
    np.testing.assert_allclose(o, expected, rtol=1e-12)
    np.testing.assert_allclose(ndc(o, (hw, -hh, -n)), [1.0, -1.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(ndc(o, (-hw, hh, -f)), [-1.0, 1.0, 1.0], atol=1e-12)


# ---------------------------------------------------------------------------
# JSON

def sample_camera() -> Camera:
    view = look_at((3.0, -4.0, 2.0), (0.5, 0.25, -1.0), (0.0, 0.0, 1.0))
    return Camera(320, 200, view, perspective(35.0, 1.6, 0.7, 30.0))


def test_to_dict_format():
    cam = sample_camera()
    d = cam.to_dict()
    assert set(d) == {"width", "height", "view", "projection"}
    assert d["width"] == 320 and d["height"] == 200
    for key in ("view", "projection"):
        assert isinstance(d[key], list) and len(d[key]) == 4
        assert all(isinstance(row, list) and len(row) == 4 for row in d[key])
        assert all(isinstance(x, float) for row in d[key] for x in row)
    np.testing.assert_array_equal(np.array(d["view"]), cam.view)
    json.dumps(d)                                  # plain JSON data


def test_round_trip_dict_and_json():
    cam = sample_camera()
    for back in (Camera.from_dict(cam.to_dict()), Camera.from_dict(json.loads(json.dumps(cam.to_dict()))),
                 Camera.from_json(cam.to_json())):
        assert (back.width, back.height) == (320, 200)
        np.testing.assert_array_equal(back.view, cam.view)          # bit-exact through JSON
        np.testing.assert_array_equal(back.projection, cam.projection)


def good_dict() -> dict:
    return sample_camera().to_dict()


def with_(**changes) -> str:
    d = good_dict()
    for k, v in changes.items():
        if v is KeyError:
            del d[k]
        else:
            d[k] = v
    return json.dumps(d)


@pytest.mark.parametrize("text,words", [
    ("{", ["json"]),
    ("not json at all", ["json"]),
    ("[1, 2, 3]", ["object"]),
    (with_(view=KeyError), ["missing", "view"]),
    (with_(width=KeyError, projection=KeyError), ["missing", "width", "projection"]),
    (with_(view=[[1, 0, 0], [0, 1, 0], [0, 0, 1]]), ["view", "4x4"]),
    (with_(projection=[1, 2, 3, 4]), ["projection", "4x4"]),
    (with_(projection="identity"), ["projection"]),
    (with_(view=[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, "x"]]), ["view"]),
    (with_(width=0), ["width"]),
    (with_(height=-3), ["height"]),
    (with_(width=12.5), ["width"]),
    (with_(height="600"), ["height"]),
    (with_(projection=np.zeros((4, 4)).tolist()), ["projection", "singular"]),
    (with_(view=[[1, 0, 0, 0], [2, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), ["view", "singular"]),
])
def test_from_json_errors(text, words):
    with pytest.raises(CameraError) as info:
        Camera.from_json(text)
    msg = str(info.value).lower()
    for w in words:
        assert w.lower() in msg, (w, msg)


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_from_json_non_finite(literal):
    d = good_dict()
    text = json.dumps(d).replace(repr(d["view"][0][3]), literal, 1)
    assert literal in text
    with pytest.raises(CameraError, match="(?i)view.*finite|finite.*view"):
        Camera.from_json(text)


def test_camera_error_is_value_error():
    assert issubclass(CameraError, ValueError)


# ---------------------------------------------------------------------------
# eye depth

def test_eye_depth_perspective():
    n, f = 0.5, 40.0
    cam = Camera(5, 3, np.eye(4), perspective(50.0, 5 / 3, n, f))
    depths = np.array([[0.5, 1.0, 2.0, 7.5, 40.0],
                       [3.0, np.nan, 12.0, 0.75, 25.0],
                       [1.5, 2.5, np.nan, 33.0, 0.6]])
    # NDC z of an eye depth d (hand-derived): z = (f + n)/(f - n) - 2 f n / ((f - n) d)
    z = (f + n) / (f - n) - 2 * f * n / ((f - n) * depths)
    z = np.where(np.isnan(depths), np.inf, z).astype(np.float32)
    out = cam.eye_depth(z)
    assert out.dtype == np.float32 and out.shape == (3, 5)
    empty = np.isnan(depths)
    assert np.all(np.isposinf(out[empty]))
    np.testing.assert_allclose(out[~empty], depths[~empty], rtol=2e-4)


def test_eye_depth_orthographic():
    n, f = 1.0, 11.0
    cam = Camera(4, 2, np.eye(4), orthographic(2.0, 1.0, n, f))
    depths = np.array([[1.0, 2.0, 6.0, 11.0], [np.nan, 3.25, 9.5, np.nan]])
    z = (2 * depths - (f + n)) / (f - n)              # hand-derived NDC z of eye depth d
    z = np.where(np.isnan(depths), np.inf, z).astype(np.float32)
    out = cam.eye_depth(z)
    empty = np.isnan(depths)
    assert np.all(np.isposinf(out[empty]))
    np.testing.assert_allclose(out[~empty], depths[~empty], rtol=1e-5)


def test_eye_depth_all_empty():
    cam = Camera(3, 2, np.eye(4), perspective(40.0, 1.5, 0.1, 10.0))
    out = cam.eye_depth(np.full((2, 3), np.inf, np.float32))
    assert out.shape == (2, 3) and np.all(np.isposinf(out))


def test_camera_helpers():
    cam = sample_camera()
    np.testing.assert_allclose(cam.eye_position(), [3.0, -4.0, 2.0], atol=1e-12)
    np.testing.assert_allclose(cam.view_projection(), cam.projection @ cam.view)
    pts = np.array([[0.5, 0.25, -1.0], [1.0, 2.0, 3.0]])
    clip = cam.world_to_clip(pts)
    for p, c in zip(pts, clip):
        np.testing.assert_allclose(c, cam.projection @ cam.view @ np.append(p, 1.0), atol=1e-12)
    assert cam.aspect == pytest.approx(1.6)
