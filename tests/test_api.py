"""The Python API validates like the CLI; lighting defaults; colours; warnings; per-command help."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from click.testing import CliRunner

import surfcli
from surfcli.cli import cli
from surfcli.notices import SurfcliWarning

SMALL = dict(size=(40, 30), aa=1, grid=(12, 12), axes="none", aspect="equal")    # the bare surface


def cli_run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


# ---------------------------------------------------------------------------
# every option takes its Python value or the CLI's text, and a bad one is a ValueError naming it

def test_text_forms_are_accepted_everywhere():
    a = surfcli.plot("sin(x)*y", x=(-2, 2), y=(0, math.pi), grid=(12, 10), size=(40, 30), aa=2, azimuth=25,
                     elevation=40, zoom=1.2, color=(0.2, 0.4, 0.6), max_memory=1 << 29, lines=(4, 4))
    b = surfcli.plot("sin(x)*y", x="-2:2", y="0:pi", grid="12x10", size="40x30", aa="2", azimuth="25",
                     elevation="40", zoom="1.2", color="0.2,0.4,0.6", max_memory="512M", lines="4x4")
    np.testing.assert_array_equal(a.color, b.color)
    c = surfcli.param("u", "v", "u*v", u="0:1", v="-1:1", lights="ambient 0.5", **SMALL)
    d = surfcli.param("u", "v", "u*v", u=(0, 1), v=(-1, 1), lights=["ambient 0.5"], **SMALL)
    np.testing.assert_array_equal(c.color, d.color)


@pytest.mark.parametrize("option,value", [
    ("azimuth", "thirty"), ("azimuth", [30]), ("azimuth", float("nan")), ("elevation", "1e999"),
    ("aa", 2.5), ("aa", 0), ("aa", True), ("size", "640by480"), ("size", (640,)), ("size", (0, 10)),
    ("fov", 180), ("zoom", -1), ("ortho", "yes"), ("shade", "phong!"), ("cull", 1), ("hidden", "zbuf"),
    ("style", "surface+"), ("color", (2, 0, 0)), ("background", "notacolour"), ("line_width", "wide"),
    ("threads", 0), ("max_memory", "lots"), ("lights", [3]), ("lights", "laser 1"), ("camera", 42),
    ("hide_lines", 1), ("ambient", -0.5), ("lines", "10"),
])
def test_bad_values_are_value_errors_naming_the_option(option, value):
    with pytest.raises(ValueError) as info:
        surfcli.plot("x", **{**SMALL, option: value})
    text = str(info.value).lower()
    words = {"lights": ("light",), "camera": ("camera",), "ambient": ("ambient",)}.get(option, (option,))
    assert any(w in text for w in words), text


def test_unknown_options_are_type_errors_like_any_python_call():
    with pytest.raises(TypeError, match="unknown render option: azimut"):
        surfcli.plot("x", azimut=30)


def test_bad_ranges_grids_and_expressions_name_what_is_wrong():
    with pytest.raises(ValueError, match="x range"):
        surfcli.plot("x", x="0:", **SMALL)
    with pytest.raises(ValueError, match="grid"):
        surfcli.plot("x", size=(40, 30), grid="12")
    with pytest.raises(ValueError, match="expression must be text"):
        surfcli.plot(42, **SMALL)


# ---------------------------------------------------------------------------
# Python callables, as matplotlib users write them

def test_plot_takes_a_vectorised_python_function():
    text = surfcli.plot("sin(x)*cos(y)", **SMALL)
    called = []

    def f(x, y):
        called.append((x.shape, y.shape))
        return np.sin(x) * np.cos(y)

    fn = surfcli.plot(f, **SMALL)
    np.testing.assert_array_equal(fn.color, text.color)
    assert called[0] == ((12, 12), (12, 12)), "called once on full grids, as on np.meshgrid arrays"
    assert fn.mesh.name == "z = f(x, y)"
    # holes where it is undefined, as for expressions; a constant is spread over the grid
    holes = surfcli.plot(lambda x, y: np.where(x > 0, np.sin(y), np.nan), **SMALL)
    assert holes.mesh.n_faces < text.mesh.n_faces
    flat = surfcli.plot(lambda x, y: 1.0, **SMALL)
    np.testing.assert_allclose(flat.mesh.vertices[:, 2], 1.0)


def test_param_takes_python_functions_and_mixes_them_with_text():
    a = surfcli.param("cos(u)*cos(v)", "sin(u)*cos(v)", "sin(v)", u=(0, 2 * np.pi), v=(-1.5, 1.5), **SMALL)
    b = surfcli.param(lambda u, v: np.cos(u) * np.cos(v), lambda u, v: np.sin(u) * np.cos(v), "sin(v)",
                      u=(0, 2 * np.pi), v=(-1.5, 1.5), **SMALL)
    np.testing.assert_array_equal(a.color, b.color)
    lines = surfcli.param(lambda u, v: u, lambda u, v: v, lambda u, v: u * v, style="lines", **SMALL)
    assert lines.stats["lines"] > 0


def test_python_functions_that_are_not_vectorised_get_a_clear_error():
    with pytest.raises(ValueError, match="np.sin, not math.sin"):
        surfcli.plot(lambda x, y: math.sin(x), **SMALL)
    with pytest.raises(ValueError, match="shape"):
        surfcli.plot(lambda x, y: np.zeros(3), **SMALL)
    with pytest.raises(ValueError, match="complex"):
        surfcli.plot(lambda x, y: x + 1j * y, **SMALL)


# ---------------------------------------------------------------------------
# lights: one --light keeps an ambient term

TORUS = ("(2+cos(v))*cos(u)", "(2+cos(v))*sin(u)", "sin(v)")


def torus(**kw):
    return surfcli.param(*TORUS, u=(0, 2 * np.pi), v=(0, 2 * np.pi), grid=(40, 24), size=(80, 60), aa=1,
                         color=(1, 1, 1), shade="none" if kw.pop("unlit", False) else "gouraud", **kw)


def test_one_light_keeps_an_ambient_term():
    """A single lamp from above used to turn the underside pitch black."""
    lamp = ["directional dir=0,0,1 space=world"]
    lit = torus(lights=lamp, elevation=-30)
    drawn = np.isfinite(lit.depth)
    assert lit.color[drawn].min() >= round(0.25 * 255) - 1        # the ambient floor, even underneath
    dark = torus(lights=lamp, elevation=-30, ambient=0)
    assert dark.color[np.isfinite(dark.depth)].min() <= 2
    brighter = torus(lights=lamp, elevation=-30, ambient=0.5)
    assert brighter.color[drawn].min() >= round(0.5 * 255) - 1
    # an ambient light among the lights is the ambient term: nothing is added
    own = torus(lights=lamp + ["ambient 0.1"], elevation=-30)
    assert abs(int(own.color[drawn].min()) - round(0.1 * 255)) <= 1
    with pytest.raises(ValueError, match="ambient"):
        torus(lights=lamp + ["ambient 0.1"], ambient=0.3)


def test_ambient_with_the_default_lights():
    default = torus()
    same = torus(ambient=0.25)
    np.testing.assert_array_equal(default.color, same.color)
    off = torus(ambient=0)
    assert off.color.astype(int).sum() < default.color.astype(int).sum()


def test_light_rig_rules():
    from surfcli.shading import DEFAULT_AMBIENT, Light, default_lights, light_rig
    assert light_rig() == default_lights()
    lamp = Light("directional", 1.0, direction=(0.0, 0.0, 1.0))
    assert light_rig([lamp]) == (Light("ambient", DEFAULT_AMBIENT), lamp)
    assert light_rig([lamp], 0) == (lamp,)
    assert light_rig([lamp, Light("ambient", 0.1)]) == (lamp, Light("ambient", 0.1))
    assert [x.kind for x in light_rig(None, 0)] == ["directional", "directional"]
    assert light_rig(None, 0.5)[0] == Light("ambient", 0.5)


def test_cli_ambient_and_its_help(tmp_path):
    out = tmp_path / "t.png"
    res = cli_run("param", *TORUS, "--u", "0:2*pi", "--v", "0:2*pi", "--size", "60x45", "--aa", "1",
                  "--light", "directional dir=0,0,1 space=world", "--elevation", "-30", "-o", out)
    assert res.exit_code == 0, res.output
    res = cli_run("plot", "x", "--ambient", "0.2", "--light", "ambient 0.1", "-o", out)
    assert res.exit_code == 2 and "ambient" in res.output and "Traceback" not in res.output
    text = " ".join(cli_run("render", "--help").output.split())
    assert "--ambient I" in text and "kept unless one of them is ambient" in text


# ---------------------------------------------------------------------------
# colours: every CSS name, alpha kept (with a warning until it is drawn)

def test_css_names_reach_the_picture(tmp_path):
    a = surfcli.plot("0", color="rebeccapurple", shade="none", **SMALL)
    assert tuple(a.color[15, 20]) == (0x66, 0x33, 0x99)
    res = cli_run("plot", "0", "--color", "papaya whip", "--shade", "none", "--size", "40x30", "--aa", "1",
                  "-o", tmp_path / "css.png")
    assert res.exit_code == 0, res.output
    res = cli_run("plot", "0", "--color", "steelblu", "-o", tmp_path / "css.png")
    assert res.exit_code == 2 and "did you mean steelblue" in res.output


def test_colour_alpha_is_the_surfaces_opacity_and_ignored_for_lines(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        settings = surfcli.settings_from(color="#ff000080", back_color="#f008")
    assert settings.color == (1.0, 0.0, 0.0, 128 / 255)
    assert settings.back_color[3] == pytest.approx(0x88 / 255)
    # the colour's alpha draws as --opacity does (both sides take their own colour's alpha)
    a = surfcli.plot("x*y", color="#ff000080", back_color="#ff000080", **SMALL)
    b = surfcli.plot("x*y", color="#ff0000", opacity=128 / 255, **SMALL)
    assert np.array_equal(a.color, b.color)
    assert not np.array_equal(a.color, surfcli.plot("x*y", color="#ff0000", **SMALL).color)
    with pytest.warns(SurfcliWarning, match="alpha.*ignored"):
        surfcli.settings_from(line_color="#00000080")
    res = cli_run("plot", "x", "--line-color", "#ff000080", *("--size", "20x15"), "-o", tmp_path / "alpha.png")
    assert res.exit_code == 0 and res.stderr.count("warning: line_color (--line-color): the colour's alpha") == 1


# ---------------------------------------------------------------------------
# nothing visible: a warning, not a silent blank image

def test_edge_on_view_warns_that_nothing_is_visible(tmp_path):
    with pytest.warns(SurfcliWarning, match="nothing is visible.*edge-on"):
        surfcli.plot("0*x", elevation=0, **SMALL)
    out = tmp_path / "e.png"
    res = cli_run("plot", "0*x", "--elevation", "0", "--size", "40x30", "-o", out)
    assert res.exit_code == 0 and out.exists()
    assert "warning: nothing is visible" in res.stderr and res.stderr.count("\n") == 1
    res = cli_run("plot", "sin(x)", "--size", "40x30", "-o", out)
    assert res.exit_code == 0 and "warning" not in res.stderr


def test_everything_culled_warns_with_the_reason():
    with pytest.warns(SurfcliWarning, match="--cull back removed all"):
        surfcli.plot("x", cull="back", elevation=-40, **SMALL)


# ---------------------------------------------------------------------------
# each command's help speaks of what that command does

def test_help_speaks_of_each_commands_source():
    helps = {cmd: " ".join(cli_run(cmd, "--help").output.split()) for cmd in ("plot", "param", "render")}
    assert "vertex colours" not in helps["plot"] and "vertex colours" not in helps["param"]
    assert "the file's vertex colours" in helps["render"]
    assert "x = x_k" in helps["plot"] and "u = u_k" not in helps["plot"]
    assert "u = u_k" in helps["param"] and "x = x_k" not in helps["param"]
    assert "no parameter lines" in helps["render"] and "x = x_k" not in helps["render"]
    assert "mesh file" not in helps["plot"] and "mesh file" not in helps["param"]


def test_help_lists_every_function_and_its_examples_run(tmp_path, monkeypatch):
    import imageio.v3 as iio
    import re
    monkeypatch.chdir(tmp_path)                  # the examples' own files: a photo to drape
    iio.imwrite(tmp_path / "photo.jpg", np.full((16, 16, 3), 200, dtype=np.uint8))
    from surfcli.cli import EXPRESSION_FUNCTIONS, PARAM_EPILOG, PLOT_EPILOG
    from surfcli.sources.expression import FUNCTION_NAMES
    assert sorted(EXPRESSION_FUNCTIONS) == sorted(FUNCTION_NAMES)
    import shlex
    for epilog in (PLOT_EPILOG, PARAM_EPILOG):
        for line in epilog.splitlines():
            line = line.strip()
            if not line.startswith("surfcli "):
                continue
            args = shlex.split(re.sub(r"\s+\(.*\)$", "", line))[1:]
            args = [a for a in args if a not in ("-o", "surface.png")]
            res = cli_run(*args, "--size", "32x24", "--aa", "1", "--grid", "20x20", "-o", tmp_path / "e.png")
            assert res.exit_code == 0 and "warning" not in res.stderr, (line, res.output)
