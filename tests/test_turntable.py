"""Turntables: --turntable N, surfcli.turntable(), their framing and formats."""

from __future__ import annotations

import io
from dataclasses import replace

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import surfcli
from surfcli.camera import orbit_azimuths
from surfcli.cli import cli
from surfcli.render import Scene, render

BUNNY = Path(__file__).resolve().parents[2] / "shared" / "meshes" / "bunny.ply"
if not BUNNY.is_file():                      # a clone elsewhere (CI's): the shared folder of this machine
    BUNNY = Path("/work/shared/meshes/bunny.ply")
BUNNY = str(BUNNY)
SMALL = dict(size=(64, 48), aa=1)


def _sphere_mesh():
    f = surfcli.param("cos(u)*cos(v)", "sin(u)*cos(v)", "0.5*sin(v)", u=(0, 6.283), v=(-1.5, 1.5), grid=(24, 12),
                      **SMALL)
    return f.mesh


def _box_mesh():
    """An elongated box: its width on screen changes with the azimuth."""
    v = np.array([[x, y, z] for x in (-2.0, 2.0) for y in (-0.3, 0.3) for z in (-0.5, 0.5)])
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], dtype=np.int32)
    return surfcli.Mesh(v, faces)


def test_frame_count_and_azimuths():
    mesh = _box_mesh()
    frames = surfcli.turntable(mesh, frames=6, azimuth=10, elevation=20, **SMALL)
    assert len(frames) == 6
    assert orbit_azimuths(10, 6) == [10 + 60.0 * i for i in range(6)]
    # frame i is the single render at azimuth + 360 i / N with the turntable's camera
    for i, f in enumerate(frames):
        single = render(mesh, surfcli.settings_from(camera=f.camera, **{**SMALL, "size": None}))
        assert np.array_equal(single.color, f.color)
        eye = f.camera.eye_position()
        az = np.degrees(np.arctan2(eye[1], eye[0]))
        assert az == pytest.approx(((10 + 60 * i + 180) % 360) - 180, abs=1e-6)


def test_framing_holds_for_the_orbit():
    mesh = _box_mesh()
    frames = surfcli.turntable(mesh, frames=12, **SMALL)
    scales = {round(float(f.camera.projection[1, 1]), 12) for f in frames}
    assert len(scales) == 1                              # one zoom for every frame
    for f in frames:
        clip = f.camera.world_to_clip(mesh.vertices)
        ndc = clip[:, :2] / clip[:, 3:]
        assert np.abs(ndc).max() < 1.0                   # every corner inside the picture
        covered = (f.color != 255).any(axis=2)
        assert covered.any() and not covered[0].any() and not covered[-1].any()
        assert not covered[:, 0].any() and not covered[:, -1].any()


def test_axes_scale_is_constant():
    frames = surfcli.turntable("plot", "x*y", grid=(12, 12), frames=4, **SMALL)
    assert len(frames) == 4
    from surfcli.axes import _camera_scale
    ks = [_camera_scale(f.camera) for f in frames]
    assert max(ks) == pytest.approx(min(ks), rel=1e-12)
    fonts = {f.axes is not None for f in frames}
    assert fonts == {True}


def test_scene_renders_like_render():
    mesh = _sphere_mesh()
    settings = surfcli.settings_from(azimuth=25, **SMALL)
    scene = Scene(mesh, settings)
    assert np.array_equal(scene.render().color, render(mesh, settings).color)
    assert np.array_equal(scene.render(70.0).color, render(mesh, replace(settings, azimuth=70.0)).color)


@pytest.mark.parametrize("ext", ["gif", "webp", "apng"])
def test_pillow_formats(tmp_path, ext):
    out = tmp_path / f"spin.{ext}"
    frames = surfcli.turntable(_box_mesh(), frames=5, output=out, fps=10, **SMALL)
    assert len(frames) == 5
    im = Image.open(out)
    assert im.n_frames == 5 and im.is_animated
    assert im.size == (64, 48)
    if ext == "gif":
        assert im.info["loop"] == 0
        assert im.info["duration"] == 100
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]     # no temporary files left


@pytest.mark.parametrize("ext", ["mp4", "webm"])
def test_video_formats(tmp_path, ext):
    ffmpeg = pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / f"spin.{ext}"
    surfcli.turntable(_box_mesh(), frames=4, output=out, size=(65, 47), aa=1)      # odd: padded to even
    reader = ffmpeg.read_frames(str(out))
    meta = next(reader)
    assert tuple(meta["size"]) == (66, 48)
    assert sum(1 for _ in reader) == 4


def test_template(tmp_path):
    r = CliRunner().invoke(cli, ["render", BUNNY, "--turntable", "3", "--size", "64x48", "--aa", "1",
                                 "-o", str(tmp_path / "{index:04d}.png")])
    assert r.exit_code == 0, r.output
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["0000.png", "0001.png", "0002.png"]
    assert Image.open(tmp_path / "0001.png").size == (64, 48)


def test_cli_gif_and_default_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(cli, ["plot", "x*y", "--grid", "10x10", "--turntable", "3", "--size", "64x48",
                                 "--aa", "1", "--fps", "5"])
    assert r.exit_code == 0, r.output
    im = Image.open(tmp_path / "plot.gif")
    assert im.n_frames == 3 and im.info["loop"] == 0 and im.info["duration"] == 200


@pytest.mark.parametrize("args", [
    ["--turntable", "0"], ["--turntable", "-4"], ["--turntable", "10001"], ["--turntable", "x"],
    ["--turntable", "3", "-o", "{out}/spin.avi"], ["--turntable", "3", "-o", "{out}/spin"],
    ["--turntable", "3", "-o", "{out}/{{frame}}.png"], ["--turntable", "3", "-o", "{out}/same.png"],
    ["--turntable", "3", "-o", "{out}/a.gif", "--depth-out", "{out}/d.npy"],
    ["--turntable", "3", "-o", "{out}/a.gif", "--background", "none"],
    ["--fps", "5", "-o", "{out}/a.png"], ["--turntable", "3", "--fps", "0", "-o", "{out}/a.gif"],
])
def test_usage_errors(tmp_path, args):
    args = [a.format(out=tmp_path) for a in args]
    r = CliRunner().invoke(cli, ["param", "u", "v", "u*v", "--size", "64x48", "--aa", "1", *args])
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and len(r.output.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_api_checks():
    with pytest.raises(ValueError):
        surfcli.turntable(_box_mesh(), frames=0)
    with pytest.raises(ValueError):
        surfcli.turntable(_box_mesh(), frames=3, output="spin.avi")
    with pytest.raises(TypeError):
        surfcli.turntable(3.5, frames=3)


def test_repr_png():
    f = surfcli.render_mesh(_box_mesh(), **SMALL)
    data = f._repr_png_()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(data)).convert("RGB")), f.color)


def test_api_returns_frames_of_each_source(tmp_path):
    plot = surfcli.turntable("plot", "x*y+x", grid=(10, 10), frames=2, **SMALL)
    par = surfcli.turntable("param", "u", "v", "u*v", grid=(8, 8), frames=2, **SMALL)
    fil = surfcli.turntable(BUNNY, frames=2, output=tmp_path / "b.gif", **SMALL)
    for frames in (plot, par, fil):
        assert len(frames) == 2 and all(isinstance(f, surfcli.Frame) for f in frames)
        assert frames[0].color.shape == (48, 64, 3)
        assert not np.array_equal(frames[0].color, frames[1].color)


def test_video_without_the_extra(tmp_path, monkeypatch):
    import sys
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)          # as if not installed
    r = CliRunner().invoke(cli, ["param", "u", "v", "u*v", "--turntable", "2", "-o", str(tmp_path / "a.mp4")])
    assert r.exit_code == 2 and "surfcli[video]" in r.output and "Traceback" not in r.output
    assert list(tmp_path.iterdir()) == []
