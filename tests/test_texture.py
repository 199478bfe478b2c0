"""Tests for surfcli.texture: mip pyramids, reading images, and the OpenGL sampling reference."""

from __future__ import annotations

import os
import struct
import time
import zlib

import numpy as np
import pytest

from surfcli.texture import (Material, Pyramid, Texture, TextureError, level_sizes, load_image, pyramid,
                             sample_reference, texture_bytes)


def random_image(h, w, seed=0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (h, w, 4)).astype(np.uint8)


def box_level(level: np.ndarray) -> np.ndarray:
    """The next mip level written out texel by texel: the mean of the 2x2 (or 2x1, 1x2) box, rounded
    half up in exact integer arithmetic, the last row or column of an odd size left out."""
    h, w = level.shape[:2]
    h2, w2 = max(1, h // 2), max(1, w // 2)
    out = np.zeros((h2, w2, 4), dtype=np.uint8)
    for j in range(h2):
        for i in range(w2):
            rows = [2 * j, 2 * j + 1] if h > 1 else [0]
            cols = [2 * i, 2 * i + 1] if w > 1 else [0]
            box = [level[r, c].astype(int) for r in rows for c in cols]
            total, count = sum(box), len(box)
            out[j, i] = (2 * total + count) // (2 * count)        # floor(total / count + 1/2)
    return out


# ---------------------------------------------------------------------------
# pyramid

@pytest.mark.parametrize("h, w", [(1, 1), (1, 5), (5, 1), (2, 2), (3, 3), (4, 7), (7, 4), (8, 8), (5, 13), (1, 2),
                                  (6, 1)])
def test_pyramid_levels_match_a_direct_box_filter(h, w):
    image = random_image(h, w, seed=h * 31 + w)
    pyr = pyramid(Texture(image))
    expected = [image]
    while expected[-1].shape[:2] != (1, 1):
        expected.append(box_level(expected[-1]))
    assert pyr.levels.dtype == np.int64 and pyr.levels.shape == (len(expected), 3)
    assert pyr.texels.dtype == np.uint8 and pyr.texels.shape == (sum(e.shape[0] * e.shape[1] for e in expected), 4)
    offset = 0
    for k, level in enumerate(expected):
        lh, lw = level.shape[:2]
        assert tuple(pyr.levels[k]) == (offset, lw, lh)
        np.testing.assert_array_equal(pyr.texels[offset:offset + lw * lh].reshape(lh, lw, 4), level)
        np.testing.assert_array_equal(pyr.level(k), level)
        offset += lw * lh


def test_pyramid_sizes_are_opengl_sizes():
    assert level_sizes(5, 3) == [(5, 3), (2, 1), (1, 1)]
    assert level_sizes(1, 8) == [(1, 8), (1, 4), (1, 2), (1, 1)]
    assert level_sizes(1024, 2048)[-2:] == [(1, 2), (1, 1)] and len(level_sizes(1024, 2048)) == 12
    with pytest.raises(ValueError):
        level_sizes(0, 4)


def test_pyramid_rounds_to_nearest_and_drops_odd_edges():
    # a 3x3 image whose last row and column are white: the 1x1 level sees only the top-left 2x2
    image = np.zeros((3, 3, 4), dtype=np.uint8)
    image[2, :] = 255
    image[:, 2] = 255
    image[0, 0] = [0, 1, 3, 2]            # sums 0, 1, 3, 2 over the box: means 0, .25, .75, .5
    pyr = pyramid(image)
    assert pyr.levels.tolist() == [[0, 3, 3], [9, 1, 1]]
    assert pyr.level(1)[0, 0].tolist() == [0, 0, 1, 1]
    # one row: pairs, (1 + 2) / 2 = 1.5 rounds up, (0 + 1) / 2 = 0.5 up
    row = np.array([[[1, 0, 7, 255], [2, 1, 8, 254]]], dtype=np.uint8)
    assert pyramid(row).level(1)[0, 0].tolist() == [2, 1, 8, 255]


def test_pyramid_of_a_big_texture_is_fast():
    image = random_image(4096, 4096, seed=5)
    start = time.perf_counter()
    pyr = pyramid(image)
    elapsed = time.perf_counter() - start
    assert len(pyr.levels) == 13 and tuple(pyr.levels[-1, 1:]) == (1, 1)
    np.testing.assert_array_equal(pyr.level(1)[100:103, 200:203], box_level(image[200:206, 400:406]))
    assert elapsed < 1.0, f"pyramid of 4096x4096 took {elapsed:.2f} s"


def test_texture_bytes_counts_the_image_and_every_level():
    assert texture_bytes(4, 2) == 4 * (8 + (8 + 2 + 1))
    assert texture_bytes(1, 1) == 4 * (1 + 1)
    assert texture_bytes(5, 3) == 4 * (15 + (15 + 2 + 1))
    for w, h in [(7, 4), (64, 64), (1, 9)]:
        assert texture_bytes(w, h) == 4 * (w * h + len(pyramid(random_image(h, w)).texels))


# ---------------------------------------------------------------------------
# materials and textures

def test_texture_and_material_validate():
    with pytest.raises(ValueError):
        Texture(np.zeros((2, 2, 3), dtype=np.uint8))
    with pytest.raises(ValueError):
        Texture(np.zeros((2, 2, 4), dtype=np.float32))
    with pytest.raises(ValueError):
        Material("m", (1.0, 2.0, 0.0, 1.0))
    with pytest.raises(TypeError):
        Material("m", (1, 1, 1, 1), texture=np.zeros((2, 2, 4), np.uint8))
    m = Material("kd", (0.5, 0.25, 1.0))
    assert m.color.dtype == np.float64 and m.color.tolist() == [0.5, 0.25, 1.0, 1.0]


# ---------------------------------------------------------------------------
# reading images

def save(image, path, **options):
    image.save(path, **options)
    return path


def test_load_image_keeps_row_zero_at_the_top(tmp_path):
    from PIL import Image

    a = np.zeros((3, 2, 3), dtype=np.uint8)
    a[0] = [255, 0, 0]
    a[2] = [0, 0, 255]
    tex = load_image(save(Image.fromarray(a), tmp_path / "rows.png"))
    assert tex.image.shape == (3, 2, 4) and tex.image.dtype == np.uint8
    assert tex.image[0, 0].tolist() == [255, 0, 0, 255]
    assert tex.image[2, 1].tolist() == [0, 0, 255, 255]
    assert tex.source == str(tmp_path / "rows.png")


def test_load_image_converts_every_mode_to_rgba(tmp_path):
    from PIL import Image

    grey = np.array([[0, 100, 255]], dtype=np.uint8)
    tex = load_image(save(Image.fromarray(grey, "L"), tmp_path / "l.png"))
    assert tex.image[0].tolist() == [[0, 0, 0, 255], [100, 100, 100, 255], [255, 255, 255, 255]]

    la = np.array([[[10, 0], [20, 128]]], dtype=np.uint8)
    tex = load_image(save(Image.fromarray(la, "LA"), tmp_path / "la.png"))
    assert tex.image[0].tolist() == [[10, 10, 10, 0], [20, 20, 20, 128]]

    p = Image.new("P", (3, 1))
    p.putpalette([10, 20, 30, 40, 50, 60, 70, 80, 90])
    p.putdata([0, 1, 2])
    tex = load_image(save(p, tmp_path / "p.png", transparency=1))
    assert tex.image[0].tolist() == [[10, 20, 30, 255], [40, 50, 60, 0], [70, 80, 90, 255]]

    sixteen = np.array([[0, 128, 129, 257, 32896, 65535]], dtype=np.uint16)
    path = save(Image.fromarray(sixteen), tmp_path / "g16.png")
    assert Image.open(path).mode.startswith("I")
    tex = load_image(path)
    assert tex.image[0, :, 0].tolist() == [0, 0, 1, 1, 128, 255]          # round(v * 255 / 65535)
    assert (tex.image[0, :, 3] == 255).all() and (tex.image[..., 1] == tex.image[..., 0]).all()

    cmyk = Image.new("CMYK", (3, 1))
    for i, px in enumerate([(255, 0, 0, 0), (0, 0, 0, 255), (0, 0, 0, 0)]):
        cmyk.putpixel((i, 0), px)
    tex = load_image(save(cmyk, tmp_path / "c.tif"))
    assert tex.image[0].tolist() == [[0, 255, 255, 255], [0, 0, 0, 255], [255, 255, 255, 255]]

    bits = Image.new("1", (2, 1))
    bits.putpixel((1, 0), 1)
    tex = load_image(save(bits, tmp_path / "b.png"))
    assert tex.image[0].tolist() == [[0, 0, 0, 255], [255, 255, 255, 255]]

    rgba = random_image(4, 5, seed=9)
    np.testing.assert_array_equal(load_image(save(Image.fromarray(rgba, "RGBA"), tmp_path / "a.png")).image, rgba)

    floats = np.array([[0.0, 0.5, 1.0, 2.0]], dtype=np.float32)
    tex = load_image(save(Image.fromarray(floats, "F"), tmp_path / "f.tif"))
    assert tex.image[0, :, 0].tolist() == [0, 128, 255, 255]


def tiny_png(path, width=1, height=1) -> bytes:
    """A valid 1x1 PNG whose IHDR then claims width x height (CRC fixed), so a decoder would run dry."""
    from PIL import Image

    Image.new("RGB", (1, 1), (1, 2, 3)).save(path)
    data = bytearray(path.read_bytes())
    assert data[12:16] == b"IHDR"
    data[16:24] = struct.pack(">II", width, height)
    data[29:33] = struct.pack(">I", zlib.crc32(bytes(data[12:29])) & 0xFFFFFFFF)
    path.write_bytes(bytes(data))
    return bytes(data)


def test_a_huge_header_is_refused_before_decoding(tmp_path, monkeypatch):
    from PIL import ImageFile

    path = tmp_path / "huge.png"
    tiny_png(path, 8000, 8000)

    def no_decoding(self, *args, **kwargs):
        raise AssertionError("the image was decoded")

    with monkeypatch.context() as patch:
        patch.setattr(ImageFile.ImageFile, "load", no_decoding)
        with pytest.raises(TextureError) as info:
            load_image(path, max_bytes=100 << 20, name="huge.png")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("texture huge.png is 8000x8000 pixels, which needs about ")
    assert message.endswith("over the memory budget of 100.0 MiB; raise it with --max-memory")
    need = texture_bytes(8000, 8000) / 2 ** 20
    assert f"{need:.1f} MiB" in message
    assert isinstance(info.value, ValueError)
    # within a budget the same file is decoded, and its missing pixel data is then the problem
    with pytest.raises(TextureError, match="cannot be read as an image"):
        load_image(path, max_bytes=1 << 40)


def test_a_decompression_bomb_is_refused(tmp_path):
    path = tmp_path / "bomb.png"
    tiny_png(path, 30000, 30000)
    with pytest.raises(TextureError, match="too large to read") as info:
        load_image(path, max_bytes=1 << 50)
    assert "\n" not in str(info.value)


def test_unreadable_images_are_one_line_errors(tmp_path):
    with pytest.raises(TextureError, match=r"^texture .*nothere\.png is missing$"):
        load_image(tmp_path / "nothere.png")
    with pytest.raises(TextureError, match="is a folder"):
        load_image(tmp_path)
    (tmp_path / "text.png").write_bytes(b"not an image at all")
    with pytest.raises(TextureError, match="cannot be read as an image"):
        load_image(tmp_path / "text.png")
    from PIL import Image

    whole = tmp_path / "whole.png"
    Image.fromarray(random_image(64, 64)).save(whole)
    (tmp_path / "cut.png").write_bytes(whole.read_bytes()[:200])
    with pytest.raises(TextureError, match="cannot be read as an image") as info:
        load_image(tmp_path / "cut.png")
    assert "\n" not in str(info.value)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_is_not_opened(tmp_path):
    fifo = tmp_path / "pipe.png"
    os.mkfifo(fifo)
    with pytest.raises(TextureError, match="is not a regular file"):
        load_image(fifo)


# ---------------------------------------------------------------------------
# the sampling reference

def texture_4x2() -> np.ndarray:
    """(2, 4, 4): row 0 (the top) and row 1, texels chosen so every mix is distinguishable."""
    top = [[0, 0, 0, 255], [40, 0, 0, 255], [80, 0, 0, 255], [120, 0, 0, 255]]
    bottom = [[0, 200, 0, 255], [40, 200, 0, 255], [80, 200, 0, 255], [120, 200, 0, 255]]
    return np.array([top, bottom], dtype=np.uint8)


def test_nearest_and_bilinear_reproduce_texels_at_their_centres():
    image = texture_4x2()
    pyr = pyramid(image)
    h, w = 2, 4
    j, i = np.mgrid[0:h, 0:w]
    s = (i + 0.5) / w
    t = 1.0 - (j + 0.5) / h                 # row j counted from the top
    expected = image.reshape(-1, 4) / 255.0
    for filt in ("nearest", "bilinear", "trilinear"):
        for wrap in ("repeat", "clamp"):
            np.testing.assert_allclose(sample_reference(pyr, s, t, filt, wrap), expected, atol=1e-12)


def test_t_grows_upwards():
    pyr = pyramid(texture_4x2())
    top = sample_reference(pyr, [0.1], [0.9], "nearest", "clamp")
    bottom = sample_reference(pyr, [0.1], [0.1], "nearest", "clamp")
    assert top[0, 1] == 0.0 and bottom[0, 1] == pytest.approx(200 / 255)


def test_bilinear_weights_and_wrapping():
    pyr = pyramid(texture_4x2())
    # halfway between columns 1 and 2 of the top row: x = s w - 0.5 = 1.5
    out = sample_reference(pyr, [0.5], [0.75], "bilinear", "repeat")
    assert out[0, 0] == pytest.approx(60 / 255) and out[0, 1] == 0.0
    # a quarter of the way from column 0 to column 1, and halfway between the rows
    out = sample_reference(pyr, [(0.5 + 0.25) / 4], [0.5], "bilinear", "clamp")
    assert out[0, 0] == pytest.approx(10 / 255) and out[0, 1] == pytest.approx(100 / 255)
    # at the left edge x = -0.5: repeat mixes the last column in, clamp stays on the first
    repeat = sample_reference(pyr, [0.0], [0.75], "bilinear", "repeat")
    clamp = sample_reference(pyr, [0.0], [0.75], "bilinear", "clamp")
    assert repeat[0, 0] == pytest.approx(60 / 255) and clamp[0, 0] == 0.0
    # at the top edge y = -0.5: repeat mixes the bottom row in
    repeat = sample_reference(pyr, [0.125], [1.0], "bilinear", "repeat")
    assert repeat[0, 1] == pytest.approx(100 / 255)
    # repeat is periodic, also for negative coordinates; clamp holds the edge texel
    s = np.array([0.3, 0.55, 0.9])
    t = np.array([0.2, 0.6, 0.8])
    for filt in ("nearest", "bilinear"):
        base = sample_reference(pyr, s, t, filt, "repeat")
        np.testing.assert_allclose(sample_reference(pyr, s + 3, t - 2, filt, "repeat"), base, atol=1e-9)
        np.testing.assert_allclose(sample_reference(pyr, s - 1, t + 5, filt, "repeat"), base, atol=1e-9)
    far = sample_reference(pyr, [7.0, -7.0], [0.75, 0.75], "nearest", "clamp")
    assert far[:, 0].tolist() == [120 / 255, 0.0]
    wrapped = sample_reference(pyr, [-0.1], [0.75], "nearest", "repeat")          # s = 0.9: column 3
    assert wrapped[0, 0] == pytest.approx(120 / 255)


def test_trilinear_picks_and_blends_mip_levels():
    pyr = pyramid(random_image(8, 16, seed=4))          # 16 wide, 8 high: levels 16x8 8x4 4x2 2x1 1x1
    s = np.array([0.3, 0.61, 0.05])
    t = np.array([0.45, 0.2, 0.97])
    level0 = sample_reference(pyr, s, t, "bilinear", "repeat")
    # no derivatives, or magnification (rho <= 1): level 0
    np.testing.assert_allclose(sample_reference(pyr, s, t, "trilinear", "repeat"), level0)
    np.testing.assert_allclose(sample_reference(pyr, s, t, "trilinear", "repeat", dsdx=1 / 16), level0)

    def on_level(k):
        one = Pyramid(pyr.level(k).reshape(-1, 4).copy(), np.array([[0, *pyr.levels[k, 1:]]]))
        return sample_reference(one, s, t, "bilinear", "repeat")

    assert not np.allclose(on_level(1), on_level(2))
    # rho = 2 texels per sample step: lambda = 1, exactly level 1
    np.testing.assert_allclose(sample_reference(pyr, s, t, "trilinear", "repeat", dsdx=2 / 16), on_level(1))
    # t's derivative is scaled by the height (8), s's by the width (16); the larger of x and y counts
    np.testing.assert_allclose(sample_reference(pyr, s, t, "trilinear", "repeat", dsdx=1 / 16, dtdy=4 / 8),
                               on_level(2))
    np.testing.assert_allclose(sample_reference(pyr, s, t, "trilinear", "repeat", dtdx=2 / 8, dsdy=1 / 16),
                               on_level(1))
    # rho = hypot(3, 4) = 5 texels: lambda = log2(5), a blend of levels 2 and 3
    lam = np.log2(5.0)
    np.testing.assert_allclose(sample_reference(pyr, s, t, "trilinear", "repeat", dsdx=3 / 16, dtdx=4 / 8),
                               (3 - lam) * on_level(2) + (lam - 2) * on_level(3), atol=1e-12)
    # lambda = 1.5: half of level 1, half of level 2
    np.testing.assert_allclose(sample_reference(pyr, s, t, "trilinear", "repeat", dsdy=2 ** 1.5 / 16),
                               0.5 * on_level(1) + 0.5 * on_level(2), atol=1e-12)
    # far beyond the last level: the 1x1 level
    out = sample_reference(pyr, s, t, "trilinear", "repeat", dsdy=1000.0, dtdy=1000.0)
    np.testing.assert_allclose(out, np.repeat(pyr.level(4).reshape(1, 4) / 255.0, 3, axis=0))


def test_a_checkerboard_averages_to_grey():
    j, i = np.mgrid[0:8, 0:8]
    v = np.where((i + j) % 2 == 0, 255, 0).astype(np.uint8)
    pyr = pyramid(np.stack([v, v, v, np.full_like(v, 255)], axis=-1))
    for k in range(1, 4):
        assert (pyr.level(k)[..., :3] == 128).all()      # 127.5 rounded up
    out = sample_reference(pyr, [0.37], [0.81], "trilinear", "clamp", dsdx=0.25)
    assert out[0].tolist() == [128 / 255, 128 / 255, 128 / 255, 1.0]


def test_sample_reference_rejects_what_it_cannot_do():
    pyr = pyramid(texture_4x2())
    with pytest.raises(ValueError, match="filter"):
        sample_reference(pyr, [0.5], [0.5], "cubic", "repeat")
    with pytest.raises(ValueError, match="wrap"):
        sample_reference(pyr, [0.5], [0.5], "nearest", "mirror")
    with pytest.raises(ValueError, match="finite"):
        sample_reference(pyr, [np.nan], [0.5], "nearest", "repeat")
    out = sample_reference(pyr, np.full((2, 3), 0.5), 0.5, "bilinear", "clamp")
    assert out.shape == (6, 4) and out.dtype == np.float64
