"""Tests for surfcli.colors: every accepted colour form and every error."""

import numpy as np
import pytest

from surfcli.colors import COLOR_NAMES, parse_color, to_uint8

REQUIRED_NAMES = (
    "black white red green blue yellow cyan magenta gray grey orange purple brown "
    "pink navy teal olive maroon lime silver gold skyblue steelblue lightgray darkgray"
).split()


@pytest.mark.parametrize("name", REQUIRED_NAMES)
def test_required_names_exist(name):
    rgb = parse_color(name)
    assert rgb.shape == (3,)
    assert rgb.dtype == np.float64
    assert np.all((rgb >= 0) & (rgb <= 1))


@pytest.mark.parametrize("text, expected", [
    ("black", (0, 0, 0)),
    ("white", (255, 255, 255)),
    ("red", (255, 0, 0)),
    ("green", (0, 128, 0)),        # CSS green, not X11
    ("lime", (0, 255, 0)),
    ("blue", (0, 0, 255)),
    ("gray", (128, 128, 128)),
    ("grey", (128, 128, 128)),
    ("orange", (255, 165, 0)),
    ("skyblue", (135, 206, 235)),
    ("steelblue", (70, 130, 180)),
    ("lightgray", (211, 211, 211)),
    ("darkgray", (169, 169, 169)),
    ("gold", (255, 215, 0)),
])
def test_name_values(text, expected):
    np.testing.assert_allclose(parse_color(text) * 255, expected, atol=1e-9)


def test_names_case_and_whitespace_insensitive():
    ref = parse_color("lightgray")
    for text in ("LightGray", "  LIGHTGRAY \t", "light gray", "light-gray", "Light_Grey"):
        np.testing.assert_array_equal(parse_color(text), ref)


def test_every_table_entry_is_valid_hex():
    for name, code in COLOR_NAMES.items():
        assert name == name.lower()
        np.testing.assert_array_equal(parse_color(name), parse_color(code))


def test_table_is_read_only():
    with pytest.raises(TypeError):
        COLOR_NAMES["red"] = "#000000"


def test_hex_six_digits():
    np.testing.assert_allclose(parse_color("#3366cc"), np.array([0x33, 0x66, 0xCC]) / 255)
    np.testing.assert_allclose(parse_color("  #FF8000 "), [1.0, 128 / 255, 0.0])


def test_hex_three_digits_doubles_each():
    np.testing.assert_allclose(parse_color("#f80"), [1.0, 0x88 / 255, 0.0])
    np.testing.assert_array_equal(parse_color("#ABC"), parse_color("#aabbcc"))


def test_rgb_triple():
    rgb = parse_color("0.2,0.4,0.8")
    assert rgb.dtype == np.float64
    np.testing.assert_array_equal(rgb, [0.2, 0.4, 0.8])
    np.testing.assert_array_equal(parse_color(" 0.2 , 0.4,0.8 "), [0.2, 0.4, 0.8])
    np.testing.assert_array_equal(parse_color("0,1,1"), [0.0, 1.0, 1.0])
    np.testing.assert_array_equal(parse_color("1e-1,.5,1."), [0.1, 0.5, 1.0])


def test_returns_fresh_array():
    a = parse_color("red")
    a[:] = 0
    np.testing.assert_array_equal(parse_color("red"), [1, 0, 0])


@pytest.mark.parametrize("text", [
    "", "   ", "notacolor", "reddish", "#12", "#12345", "#12345g", "#1234567", "#123456789", "#", "12345",
    "0.2,0.4", "0.2,0.4,0.8,1,1", "0.2,0.4,0.8,2", "0.2,x,0.8", "rgb(1,2)", "1.5,0,0", "-0.1,0,0", "nan,0,0",
    "inf,0,0", "255,0,0", "0.2,,0.8",
])
def test_errors_quote_text_and_list_forms(text):
    with pytest.raises(ValueError) as info:
        parse_color(text)
    msg = str(info.value)
    assert "\n" not in msg
    assert repr(text) in msg
    for form in ("#rgb", "#rrggbb", "R,G,B"):
        assert form in msg


def test_non_string_rejected():
    with pytest.raises(ValueError):
        parse_color(None)  # type: ignore[arg-type]


def test_to_uint8_round_and_clip():
    out = to_uint8([0.0, 0.5, 1.0])
    assert out.dtype == np.uint8
    np.testing.assert_array_equal(out, [0, 128, 255])          # 127.5 rounds to even 128
    np.testing.assert_array_equal(to_uint8([-0.3, 1.7, 0.2]), [0, 255, 51])
    np.testing.assert_array_equal(to_uint8([np.nan, 1 / 255, 2.4 / 255]), [0, 1, 2])


def test_to_uint8_keeps_shape():
    img = np.full((4, 5, 3), 0.25)
    out = to_uint8(img)
    assert out.shape == (4, 5, 3)
    assert np.all(out == 64)


def test_parse_then_to_uint8_round_trips_hex():
    np.testing.assert_array_equal(to_uint8(parse_color("#3366cc")), [0x33, 0x66, 0xCC])


# ---------------------------------------------------------------------------
# every CSS name, from Pillow; alpha forms

def test_every_css_name_pillow_knows_is_accepted():
    from PIL import ImageColor
    assert len(ImageColor.colormap) >= 147
    for name in ImageColor.colormap:
        np.testing.assert_allclose(parse_color(name) * 255, ImageColor.getrgb(name)[:3], atol=1e-9)
        np.testing.assert_array_equal(parse_color(name.upper()), parse_color(name))
    for name in ("rebeccapurple", "darkslategrey", "lightgoldenrodyellow", "papayawhip", "mediumaquamarine"):
        assert name in COLOR_NAMES


@pytest.mark.parametrize("text, expected", [
    ("#f808", (255, 136, 0, 136)),
    ("#ff880080", (255, 136, 0, 128)),
    ("#FF8800", (255, 136, 0, 255)),
    ("0.2,0.4,0.8,0.5", (51, 102, 204, 127.5)),
    ("0.2,0.4,0.8", (51, 102, 204, 255)),
    ("rgb(255, 128, 0)", (255, 128, 0, 255)),
    ("rgba(255,128,0,64)", (255, 128, 0, 64)),
    ("hsl(120, 100%, 50%)", (0, 255, 0, 255)),
    ("tomato", (255, 99, 71, 255)),
])
def test_rgba_forms(text, expected):
    from surfcli.colors import parse_rgba
    rgba = parse_rgba(text)
    assert rgba.shape == (4,) and rgba.dtype == np.float64
    np.testing.assert_allclose(rgba * 255, expected, atol=1e-9)
    np.testing.assert_array_equal(parse_color(text), rgba[:3])


def test_unknown_name_suggests_close_ones():
    with pytest.raises(ValueError) as info:
        parse_color("steelblu")
    assert "did you mean steelblue" in str(info.value)


def test_coerce_rgba_names_the_argument():
    from surfcli.colors import coerce_rgba
    assert coerce_rgba((0.1, 0.2, 0.3)) == (0.1, 0.2, 0.3, 1.0)
    assert coerce_rgba("#00000080") == (0.0, 0.0, 0.0, 128 / 255)
    for bad in ((1, 2, 3), (0.1, 0.2), "nope", 5, (0.1, float("nan"), 0.2)):
        with pytest.raises(ValueError, match="background"):
            coerce_rgba(bad, "background")
