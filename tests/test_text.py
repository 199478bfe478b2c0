"""surfcli.text: the shipped font, clean(), measure(), fit(), render_mask() and draw()."""

import math
import os
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import surfcli
from surfcli import text as T

PACKAGE = Path(surfcli.__file__).parent
FONT_FILE = PACKAGE / "data" / "fonts" / "DejaVuSans.ttf"
LICENSE_FILE = PACKAGE / "data" / "fonts" / "LICENSE-DejaVu.txt"
MATH = "−×²³⁻⁰¹⁴⁵⁶⁷⁸⁹πµαβγδθλσφωΔΣΩ∞≤≥±°"
ANCHORS = [h + v for h in "lmr" for v in "tmb"]


def _changed(before, after):
    """The box (x0, y0, x1, y1) of pixels that differ, or None."""
    diff = np.any(before != after, axis=2)
    if not diff.any():
        return None
    rows, cols = np.flatnonzero(diff.any(axis=1)), np.flatnonzero(diff.any(axis=0))
    return int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1


def _clip(box, shape):
    x0, y0, x1, y1 = box
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, shape[1]), min(y1, shape[0])
    return (x0, y0, x1, y1) if x0 < x1 and y0 < y1 else None


# -- the font --------------------------------------------------------------------------------

def test_font_ships_with_the_package():
    assert FONT_FILE.is_file() and FONT_FILE.stat().st_size > 100_000
    assert LICENSE_FILE.is_file() and "Bitstream" in LICENSE_FILE.read_text()
    # (the repository's pyproject.toml: the package may be installed elsewhere, as CI installs it)
    pyproject = tomllib.loads((Path(__file__).resolve().parent.parent / "pyproject.toml").read_text())
    data = pyproject["tool"]["setuptools"]["package-data"]["surfcli"]
    assert "data/fonts/DejaVuSans.ttf" in data and "data/fonts/LICENSE-DejaVu.txt" in data


def test_font_is_the_shipped_file():
    from PIL import ImageFont
    face = T.font(14)
    assert face.getname() == ("DejaVu Sans", "Book")
    direct = ImageFont.truetype(str(FONT_FILE), 14, layout_engine=ImageFont.Layout.BASIC)
    for text in ("Hg 0.25", MATH):
        assert face.getbbox(text) == direct.getbbox(text)
        assert np.array_equal(np.asarray(face.getmask(text)), np.asarray(direct.getmask(text)))


def test_font_loads_without_system_fonts(tmp_path):
    # A copy of the package alone, with no font directories configured: the font still loads.
    script = ("import sys; from surfcli import text; f = text.font(12); "
              "print(f.getname()[0], text.measure('x', 12) != (0, 0, 0, 0), 'matplotlib' in sys.modules)")
    env = {"PATH": os.environ.get("PATH", ""), "PYTHONPATH": str(PACKAGE.parent), "HOME": str(tmp_path),
           "XDG_DATA_HOME": str(tmp_path), "XDG_DATA_DIRS": str(tmp_path), "FONTCONFIG_FILE": os.devnull}
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["DejaVu", "Sans", "True", "False"]


def test_pillow_is_not_imported_with_the_module():
    script = "import sys; import surfcli.text, surfcli.ticks; print('PIL' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(PACKAGE.parent)})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_font_sizes():
    assert T.font(14) is T.font(14.2) is T.font(13.6)
    assert T.font(0.2).size == 1 and T.font(-5).size == 1
    for bad in (float("nan"), float("inf"), 1e6, "big"):
        with pytest.raises(ValueError):
            T.font(bad)


def test_math_characters_have_glyphs():
    missing, _, _ = T.render_mask("\U0010fffd", 20)          # a private-use character: the missing-glyph box
    assert missing.size > 0
    for ch in MATH:
        mask, _, _ = T.render_mask(ch, 20)
        assert mask.size > 0 and mask.max() >= 100, ch
        assert mask.shape != missing.shape or not np.array_equal(mask, missing), f"{ch!r} has no glyph"


def test_missing_glyphs_draw_a_box():
    for text in ("中", "😀", "a中b"):
        image = np.zeros((40, 80, 3), np.uint8)
        box = T.draw(image, text, 40, 20, 16, (1, 1, 1))
        assert box is not None
        assert image.any(axis=2).sum() > 20, text


# -- clean() ---------------------------------------------------------------------------------

def test_clean_controls_and_whitespace():
    assert T.clean("  a\tb\nc\r\nd  ") == "a b c d"
    assert T.clean("x\x00y\x07z\x1b[31m\x7f\x9b") == "xyz[31m"
    assert T.clean("abc\u202edef\u2066g\u200fh") == "abcdefgh"      # bidi overrides and marks
    assert T.clean("\u2028line\u2029") == "line"
    assert T.clean("μ = 3 × 10⁻⁹ ≤ π") == "μ = 3 × 10⁻⁹ ≤ π"
    assert T.clean("") == "" and T.clean(" \t\n ") == ""


def test_clean_surrogates():
    argv = os.fsdecode(b"caf\xe9 \xff") if os.name == "posix" else "caf\udce9 \udcff"
    assert T.clean(argv) == "caf\ufffd \ufffd"
    assert T.clean("a\ud800b") == "a\ufffdb"
    assert T.clean("😀") == "😀"                       # a real astral character is kept


def test_clean_length():
    assert len(T.clean("x" * T.MAX_TEXT)) == T.MAX_TEXT
    assert T.clean(" " * 5000 + "x") == "x"             # length counts what is drawn
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"title is 100000 characters long; at most 1000"):
        T.clean("y" * 100_000, "title")
    with pytest.raises(ValueError, match="1001"):
        T.clean("y" * 1001)
    assert time.perf_counter() - t0 < 0.5
    with pytest.raises(TypeError):
        T.clean(b"bytes")


# -- measure(), render_mask(), fit() -----------------------------------------------------------

def test_measure_matches_the_mask():
    for text in ("Hg", "x", "−0.25", MATH, "A fairly long label"):
        for angle in (0, 90):
            mask, x0, y0 = T.render_mask(text, 15, angle)
            assert mask.dtype == np.uint8 and mask.ndim == 2
            assert T.measure(text, 15, angle) == (x0, y0, x0 + mask.shape[1], y0 + mask.shape[0])
            # cropped to the ink: every edge row and column has coverage
            assert mask[0].any() and mask[-1].any() and mask[:, 0].any() and mask[:, -1].any()
    x0, y0, x1, y1 = T.measure("x", 20)
    assert y1 <= 1 and y0 < -5              # "x" sits on the baseline, above the anchor point
    _, gy0, _, gy1 = T.measure("g", 20)
    assert gy1 > 2                          # a descender goes below it


def test_empty_text_has_no_ink():
    for text in ("", "   "):
        mask, x0, y0 = T.render_mask(text, 14)
        assert mask.shape == (0, 0) and (x0, y0) == (0, 0)
        assert T.measure(text, 14) == (0, 0, 0, 0)
        image = np.full((20, 20, 3), 9, np.uint8)
        assert T.draw(image, text, 10, 10, 14, (1, 1, 1)) is None
        assert np.all(image == 9)


def test_angle_90_is_the_rotated_text():
    for text in ("Colour bar: z", "g|"):
        up, ux0, uy0 = T.render_mask(text, 16)
        side, sx0, sy0 = T.render_mask(text, 16, 90)
        assert side.shape == up.shape[::-1]
        assert np.array_equal(side, np.rot90(up))        # counter-clockwise: reads bottom to top
        x0, y0, x1, y1 = T.measure(text, 16)
        assert T.measure(text, 16, 90) == (y0, -x1, y1, -x0)
    # reading bottom to top: the end of the text ("|", a full-height bar) lies in the top rows
    side, _, _ = T.render_mask("g|", 16, 90)
    bar = T.measure("|", 16)
    assert np.count_nonzero(side[0]) >= (bar[3] - bar[1]) - 1
    assert np.count_nonzero(side[-1]) < (bar[3] - bar[1]) - 1
    with pytest.raises(ValueError):
        T.measure("x", 12, 45)


def test_fit_shortens_to_the_width():
    text = "A title that is much too long for the space there is"
    assert T.fit(text, 14, 10_000) == text
    full = T.measure(text, 14)
    for width in (40, 80, 150, full[2] - full[0] - 1):
        short = T.fit(text, 14, width)
        assert short.endswith("…") and short != text
        x0, _, x1, _ = T.measure(short, 14)
        assert x1 - x0 <= width
        n = len(short) - 1
        assert text.startswith(short[:-1])
        longer = text[:n + 1].rstrip() + "…"            # the next prefix would not fit
        if longer != short:
            lx0, _, lx1, _ = T.measure(longer, 14)
            assert lx1 - lx0 > width
    assert T.fit(text, 14, 2) == ""
    assert T.fit(text, 14, float("nan")) == ""


# -- draw() ------------------------------------------------------------------------------------

@pytest.mark.parametrize("anchor", ANCHORS)
@pytest.mark.parametrize("angle", [0, 90])
def test_draw_box_is_where_the_ink_went(anchor, angle):
    for x, y, halo in [(100.0, 150.0, None), (93.3, 151.7, None), (110.5, 140.5, (0, 0, 1)),
                       (99.9, 160.2, (1, 0, 0))]:
        image = np.zeros((300, 220, 3), np.uint8)
        before = image.copy()
        box = T.draw(image, "Hg −2.5×10⁶", x, y, 13, (1, 1, 1), anchor=anchor, angle=angle, halo=halo)
        assert _changed(before, image) == box, (anchor, angle, x, y, halo)
        # the text's own ink box is the measured size, placed by the anchor
        x0, y0, x1, y1 = T.measure("Hg −2.5×10⁶", 13, angle)
        r = 0 if halo is None else T.HALO_RADIUS
        bx0, by0, bx1, by1 = box[0] + r, box[1] + r, box[2] - r, box[3] - r
        assert (bx1 - bx0, by1 - by0) == (x1 - x0, y1 - y0)
        ex = {"l": bx0, "m": (bx0 + bx1) / 2, "r": bx1}[anchor[0]]
        ey = {"t": by0, "m": (by0 + by1) / 2, "b": by1}[anchor[1]]
        assert abs(ex - x) <= 0.5 and abs(ey - y) <= 0.5
        if anchor == "lt":
            assert (bx0, by0) == (math.floor(x + 0.5), math.floor(y + 0.5))     # halves round up


def test_mm_centres_the_ink():
    image = np.zeros((60, 60, 3), np.uint8)
    box = T.draw(image, "O", 30, 30, 30, (1, 1, 1), anchor="mm")
    ink = np.argwhere(image[..., 0] > 0)
    centre = (ink.min(axis=0) + ink.max(axis=0) + 1) / 2        # (row, col) of the ink box's centre
    assert abs(centre[0] - 30) <= 1 and abs(centre[1] - 30) <= 1
    assert box == (ink[:, 1].min(), ink[:, 0].min(), ink[:, 1].max() + 1, ink[:, 0].max() + 1)


def test_colours_composite():
    color = (0.2, 0.6, 1.0)
    image = np.full((50, 90, 3), 100, np.uint8)
    box = T.draw(image, "HI■", 5, 5, 30, color, anchor="lt")
    mask, _, _ = T.render_mask("HI■", 30)
    region = image[box[1]:box[3], box[0]:box[2]].astype(np.float64)
    solid = mask == 255
    assert solid.sum() > 50
    assert np.all(region[solid] == [51, 153, 255])              # a solid interior pixel is the colour
    a = mask[..., None] / 255.0
    expected = np.floor(100 * (1 - a) + 255 * np.array(color) * a + 0.5)
    assert np.array_equal(region, expected)
    assert np.all(image[:, box[2]:] == 100) and np.all(image[box[3]:] == 100)


def test_halo_is_under_the_text():
    image = np.zeros((50, 120, 3), np.uint8)
    box = T.draw(image, "Label 3", 60, 25, 16, (1, 1, 1), halo=(0, 0, 1))
    mask, _, _ = T.render_mask("Label 3", 16)
    r = T.HALO_RADIUS
    inner = image[box[1] + r:box[3] - r, box[0] + r:box[2] - r]
    assert np.all(inner[mask == 255] == 255)                    # the text is on top
    blue_only = (image[..., 2] > 0) & (image[..., 0] == 0)
    assert blue_only.sum() > 50                                 # the halo shows around it


def test_text_outside_the_image():
    for x, y in [(-100.0, -100.0), (10_000.0, 5.0), (5.0, 1e9), (-1e12, -1e12)]:
        image = np.zeros((30, 40, 3), np.uint8)
        box = T.draw(image, "Outside", x, y, 14, (1, 1, 1), halo=(1, 0, 0))
        assert box is not None and _clip(box, image.shape) is None
        assert not image.any()
    pad = 100
    for x, y, anchor in [(0.0, 0.0, "mm"), (40.0, 30.0, "rb"), (38.0, 15.0, "lm"), (20.0, 0.0, "mb"),
                         (-3.0, 12.0, "lm")]:
        image = np.zeros((30, 40, 3), np.uint8)
        box = T.draw(image, "Partly", x, y, 14, (1, 1, 1), anchor=anchor, halo=(0, 1, 0))
        assert _clip(box, image.shape) is not None
        # the same as drawing on a bigger canvas and cutting the image out of it
        canvas = np.zeros((30 + 2 * pad, 40 + 2 * pad, 3), np.uint8)
        T.draw(canvas, "Partly", x + pad, y + pad, 14, (1, 1, 1), anchor=anchor, halo=(0, 1, 0))
        assert canvas[pad:pad + 30, pad:pad + 40].any() and canvas.sum() > image.sum()
        assert np.array_equal(image, canvas[pad:pad + 30, pad:pad + 40]), (x, y, anchor)


def test_draw_on_a_view():
    image = np.zeros((40, 100, 3), np.uint8)
    view = image[5:35, 10:90]
    box = T.draw(view, "view", 40, 15, 14, (1, 1, 1))
    assert _changed(np.zeros_like(image), image) == (box[0] + 10, box[1] + 5, box[2] + 10, box[3] + 5)


def test_draw_rejects_bad_arguments():
    image = np.zeros((20, 20, 3), np.uint8)
    for kwargs in [dict(color=(1, 1)), dict(color="red"), dict(color=(1, float("nan"), 0)),
                   dict(anchor="xx"), dict(anchor="ls"), dict(angle=180), dict(halo=(1,))]:
        args = dict(color=(1, 1, 1)) | kwargs
        with pytest.raises(ValueError):
            T.draw(image, "x", 10, 10, 12, **args)
    for bad in (np.zeros((20, 20, 4), np.uint8), np.zeros((20, 20, 3), np.float32), np.zeros((20, 20), np.uint8)):
        with pytest.raises(ValueError):
            T.draw(bad, "x", 10, 10, 12, (1, 1, 1))
    with pytest.raises(ValueError):
        T.draw(image, "x", float("nan"), 10, 12, (1, 1, 1))


def test_speed():
    T.measure("warm up", 14)
    image = np.zeros((200, 300, 3), np.uint8)
    n = 200
    t0 = time.perf_counter()
    for i in range(n):                                  # new texts each time: no cache hits
        T.measure(f"Label {i:04d}", 14)
        T.draw(image, f"Tick {i:05d}", 150, 100, 14, (1, 1, 1))
    per_call = (time.perf_counter() - t0) / (2 * n)
    assert per_call < 1e-3, f"{per_call * 1e6:.0f} µs per call"
