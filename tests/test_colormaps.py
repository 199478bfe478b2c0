"""surfcli.colormaps: the tables against matplotlib's, the lookup against
``cmap(Normalize(lo, hi)(v))``, names, reversed maps and ``--clim``."""

import importlib.resources
import os
import subprocess
import sys

import matplotlib
import numpy as np
import pytest
from matplotlib.colors import ListedColormap, Normalize

from surfcli.colormaps import NAMES, lookup, parse_clim, table
from surfcli.sources.expression import ExpressionError

REQUIRED = {"viridis", "plasma", "inferno", "magma", "cividis", "turbo", "coolwarm", "gray", "gnuplot"}


def stored():
    """The data file's arrays, read here without the module's loader."""
    path = importlib.resources.files("surfcli").joinpath("data").joinpath("colormaps.npz")
    with path.open("rb") as f, np.load(f, allow_pickle=False) as archive:
        return {name: archive[name] for name in archive.files}


def mpl_rgb(name, t):
    """matplotlib's colours (RGB, float64) at normalised values t."""
    return matplotlib.colormaps[name](t)[..., :3]


# ---------------------------------------------------------------- the data

def test_names_are_the_files_keys_sorted_case_insensitively():
    keys = stored().keys()
    assert NAMES == tuple(sorted(keys, key=str.lower))
    assert len({n.lower() for n in NAMES}) == len(NAMES)
    assert REQUIRED <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_each_map_equals_matplotlibs(name):
    rgb = stored()[name]
    assert rgb.dtype == np.float64 and rgb.shape == (256, 3)
    assert matplotlib.colormaps[name].N == 256
    np.testing.assert_array_equal(rgb, mpl_rgb(name, np.arange(256)))
    cmap = matplotlib.colormaps[name]
    if isinstance(cmap, ListedColormap):
        np.testing.assert_array_equal(rgb, np.asarray(cmap.colors, dtype=np.float64))


def test_gnuplot_is_rgbformulae_7_5_15():
    x = np.linspace(0, 1, 256)
    expected = np.stack([np.sqrt(x), x ** 3, np.clip(np.sin(2 * np.pi * x), 0, 1)], axis=1)
    np.testing.assert_allclose(stored()["gnuplot"], expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize("name", NAMES)
def test_table_is_the_data_as_fresh_float32(name):
    t = table(name)
    assert t.dtype == np.float32 and t.shape == (256, 3) and t.flags.c_contiguous and t.flags.writeable
    np.testing.assert_array_equal(t, stored()[name].astype(np.float32))
    t[:] = -1                                           # the caller's own copy
    assert table(name).min() >= 0


def test_names_are_case_insensitive():
    np.testing.assert_array_equal(table("VIRIDIS"), table("viridis"))
    np.testing.assert_array_equal(table(" rdbu "), table("RdBu"))
    np.testing.assert_array_equal(table("spectral_R"), table("Spectral")[::-1])


@pytest.mark.parametrize("name", NAMES)
def test_reversed_maps(name):
    forward, backward = table(name), table(name + "_r")
    np.testing.assert_array_equal(backward, forward[::-1])
    assert backward.flags.c_contiguous
    # matplotlib evaluates a reversed segmented map at 1 - x: equal to a few ulps
    np.testing.assert_allclose(backward, mpl_rgb(name + "_r", np.arange(256)), rtol=0, atol=1e-6)
    assert not np.array_equal(forward, backward)        # no map is symmetric


@pytest.mark.parametrize("bad", ["nope", "virdis", "viridis_rr", "_r", "", "jet r"])
def test_unknown_name_lists_the_names(bad):
    with pytest.raises(ValueError) as info:
        table(bad)
    message = str(info.value)
    assert message.startswith(f"unknown colour map {bad!r}") and "\n" not in message
    assert f"known maps: {', '.join(NAMES)}" in message


def test_unknown_name_suggests_a_close_one():
    with pytest.raises(ValueError, match=r"did you mean 'viridis'\?"):
        table("virdis")
    with pytest.raises(TypeError):
        table(None)


def test_import_reads_no_data_and_no_matplotlib():
    code = ("import sys, surfcli.colormaps as c; assert c.NAMES; "
            "assert c._data.cache_info().currsize == 0; assert 'matplotlib' not in sys.modules")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    subprocess.run([sys.executable, "-c", code], check=True, cwd=root)


# ---------------------------------------------------------------- the lookup

def probe_values(lo, hi, rng):
    """Random values over and beyond [lo, hi], its ends and their neighbours,
    every bin edge, and the infinities."""
    w = hi - lo
    edges = lo + np.arange(257) * (w / 256)
    ends = np.array([lo, hi, np.nextafter(lo, -np.inf), np.nextafter(lo, np.inf),
                     np.nextafter(hi, -np.inf), np.nextafter(hi, np.inf), -np.inf, np.inf])
    return np.concatenate([rng.uniform(lo - w / 2, hi + w / 2, 2000), edges, ends])


RANGES = [(0.0, 1.0), (-3.5, 2.25), (1e-3, 1e-3 + 1e-9), (-1e300, 1e300), (7.0, 700.0)]


@pytest.mark.parametrize("lo, hi", RANGES)
def test_lookup_picks_matplotlibs_entry(lo, hi):
    i = np.arange(256.0)
    code = np.stack([i, 255 - i, i % 7], axis=1) / 256        # each row tells its index, exactly
    v = probe_values(lo, hi, np.random.default_rng(9))
    with np.errstate(invalid="ignore"):
        expected = ListedColormap(code)(Normalize(lo, hi)(v))[:, :3]
    np.testing.assert_array_equal(lookup(v, lo, hi, code), expected)


@pytest.mark.parametrize("name", ["viridis", "gnuplot", "coolwarm", "RdBu"])
@pytest.mark.parametrize("lo, hi", RANGES)
def test_lookup_agrees_with_matplotlib(name, lo, hi):
    v = probe_values(lo, hi, np.random.default_rng(10))
    with np.errstate(invalid="ignore"):
        expected = mpl_rgb(name, Normalize(lo, hi)(v))
    np.testing.assert_array_equal(lookup(v, lo, hi, stored()[name]), expected)
    got32 = lookup(v, lo, hi, name)
    assert got32.dtype == np.float32
    np.testing.assert_array_equal(got32, expected.astype(np.float32))
    # reversed: matplotlib's own RdBu_r differs from the mirrored table by a few ulps
    with np.errstate(invalid="ignore"):
        expected_r = mpl_rgb(name + "_r", Normalize(lo, hi)(v))
    np.testing.assert_allclose(lookup(v, lo, hi, name + "_r"), expected_r, rtol=0, atol=1e-6)


def test_lookup_ends_and_out_of_range():
    t = table("viridis")
    got = lookup([0.0, 1.0, -5.0, 5.0, -np.inf, np.inf, 0.5, np.nextafter(1.0, 0)], 0.0, 1.0, "viridis")
    np.testing.assert_array_equal(got, t[[0, 255, 0, 255, 0, 255, 128, 255]])


def test_lookup_bins_on_a_small_table():
    rgb = np.arange(12, dtype=np.float64).reshape(4, 3)    # entry i is (3i, 3i+1, 3i+2)
    v = np.array([-0.1, 0.0, 0.2499, 0.25, 0.5, 0.7499, 0.75, 0.9999, 1.0, 1.1])
    got = lookup(v, 0.0, 1.0, rgb)
    np.testing.assert_array_equal(got[:, 0] / 3, [0, 0, 0, 1, 2, 2, 3, 3, 3, 3])
    np.testing.assert_array_equal(got, ListedColormap(rgb / 11)(v)[:, :3] * 11)


def test_lookup_nan_rows_and_shapes():
    v = np.array([[0.2, np.nan, 0.9], [np.nan, -1.0, 2.0]])
    got = lookup(v, 0.0, 1.0, "magma")
    assert got.shape == (2, 3, 3) and got.dtype == np.float32
    assert np.array_equal(np.isnan(got).all(axis=-1), np.isnan(v))
    assert not np.isnan(got[~np.isnan(v)]).any()
    assert lookup(0.3, 0, 1, "gray").shape == (3,)
    assert lookup([], 0, 1, "gray").shape == (0, 3)


def test_lookup_equal_limits_gives_entry_0_like_matplotlib():
    v = np.array([-1e9, 4.0, 5.0, 6.0, np.inf, -np.inf, np.nan])
    got = lookup(v, 5.0, 5.0, "turbo")
    expected = mpl_rgb("turbo", Normalize(5.0, 5.0)(v[:-1])).astype(np.float32)
    np.testing.assert_array_equal(got[:-1], expected)
    np.testing.assert_array_equal(got[:-1], np.broadcast_to(table("turbo")[0], (6, 3)))
    assert np.isnan(got[-1]).all()


@pytest.mark.parametrize("lo, hi", [(1.0, 0.0), (np.nan, 1.0), (0.0, np.inf), (-1e308, 1e308)])
def test_lookup_refuses_bad_limits(lo, hi):
    with pytest.raises(ValueError, match="the colour range"):
        lookup([0.5], lo, hi, "viridis")


def test_matplotlib_refuses_reversed_limits_too():
    with pytest.raises(ValueError, match="minvalue must be less than or equal to maxvalue"):
        Normalize(1.0, 0.0)(0.5)


@pytest.mark.parametrize("rgb", [np.zeros((256, 4)), np.zeros((0, 3)), np.zeros(3)])
def test_lookup_refuses_bad_tables(rgb):
    with pytest.raises(ValueError, match="colour table"):
        lookup([0.5], 0, 1, rgb)


# ---------------------------------------------------------------- --clim

@pytest.mark.parametrize("text, expected", [
    ("0:1", (0.0, 1.0)), (" -1 : 1 ", (-1.0, 1.0)), ("-pi:pi", (-np.pi, np.pi)),
    ("-1e3:1e3", (-1000.0, 1000.0)), ("2:2", (2.0, 2.0)), ("0:2*pi", (0.0, 2 * np.pi)),
    ((0, 1), (0.0, 1.0)), ((np.float32(0.5), 3), (0.5, 3.0)),
])
def test_parse_clim_good(text, expected):
    got = parse_clim(text)
    assert got == expected and all(type(x) is float for x in got)


@pytest.mark.parametrize("text, match", [
    ("1:0", "is reversed"), ("0:1/0", "must be finite"), ("nan:1", "must be finite"),
    ("-1e308:1e308", "too wide"), ((1, 2, 3), "'A:B' or a pair"), (("x", 1), "two numbers"),
    (None, "'A:B' or a pair"), ((0, None), "two numbers"),
])
def test_parse_clim_bad(text, match):
    with pytest.raises(ValueError, match=match) as info:
        parse_clim(text)
    assert "\n" not in str(info.value) and str(info.value).startswith("the colour range")


@pytest.mark.parametrize("text", ["1", "", "0:1:2", "a:b", ":1", "0:"])
def test_parse_clim_bad_text_is_an_expression_error(text):
    with pytest.raises(ExpressionError) as info:
        parse_clim(text)
    assert isinstance(info.value, ValueError) and "\n" not in str(info.value)
