"""surfcli.ticks: nice tick values (MaxNLocator's rules) and their labels (ScalarFormatter's)."""

import math
import re
from decimal import Decimal

import numpy as np
import pytest

from surfcli.ticks import TickLabels, format_ticks, format_value, locate, nonsingular

MINUS = "\u2212"
SUPERSCRIPTS = dict(zip("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-"))
SUP = "[⁰¹²³⁴⁵⁶⁷⁸⁹⁻]+"

# (lo, hi, nbins): negative, tiny, huge, offset, zero-width, reversed, crossing zero, 1e-300..1e300.
RANGES = [
    (0.0, 1.0, 5), (0.0, 1.0, 4), (0.0, 1.0, 10), (0.0, 1.0, 1), (0.0, 1.0, 2), (0.0, 1.0, 3),
    (-5.0, 5.0, 10), (0.0, 1000.0, 6), (0.0, 0.001, 5), (-0.3, 0.7, 7),
    (-7.3, -2.1, 6), (-1e-3, -2e-4, 5), (-123456.0, -123000.0, 4),
    (0.0, 1e-300, 5), (1e-300, 3e-300, 8), (-2e-300, 5e-301, 3),
    (-3e-12, 7e-12, 6), (1e-12, 1.00001e-12, 5), (0.0, 4e-5, 5), (0.0, 2e-4, 5),
    (0.0, 1e300, 5), (-1e300, 1e300, 4), (1e299, 9e299, 9), (1e-300, 1e300, 5),
    (0.0, 2e7, 5), (-3e6, 1e5, 6), (1e15, 1e15 + 10.0, 5),
    (1e6, 1e6 + 0.001, 5), (1e6, 1e6 + 0.001, 10), (-1e6 - 0.001, -1e6, 4),
    (2.5, 2.5 + 1e-8, 4), (999.99, 1000.01, 5), (123456.78, 123456.79, 5), (1.0, 1.0 + 1e-12, 3),
    (1.0, 1.0 + 3e-15, 10), (-1.0 - 6e-15, -1.0, 4), (1e15, 1e15 + 3.0, 10),
    (5.0, 5.0, 5), (0.0, 0.0, 5), (-2.0, -2.0, 4), (1e-12, 1e-12, 6), (1e300, 1e300, 5), (3.0, 3.0, 1),
    (1.0, 0.0, 5), (10.0, -10.0, 7), (1e6 + 0.001, 1e6, 5),
    (-0.5, 0.25, 3), (-1e-5, 1e-5, 8), (-1.7e308, 1.7e308, 5), (-1.7e308, 1.7e308, 1),
    (0.1, 0.9, 2), (0.05, 1.05, 1), (0.95, 1.05, 1),
]


def _mantissa(step):
    return step / 10.0 ** math.floor(math.log10(step) + 1e-12)


def _superscript_int(text):
    return int("".join(SUPERSCRIPTS[c] for c in text))


def _parse_offset(text):
    """(scale exponent, offset as Decimal) from an offset text such as "×10⁻⁸+2.5" or "+1.25×10⁶"."""
    m = re.fullmatch(rf"(?:×10({SUP}))?(?:([+{MINUS}])([0-9]+(?:\.[0-9]+)?)(?:×10({SUP}))?)?", text)
    assert m, f"offset text {text!r} is not ×10ⁿ±m×10ᵉ"
    exponent = _superscript_int(m.group(1)) if m.group(1) else 0
    offset = Decimal(0)
    if m.group(2):
        offset = Decimal(m.group(3)) * Decimal(10) ** (_superscript_int(m.group(4)) if m.group(4) else 0)
        if m.group(2) == MINUS:
            offset = -offset
    return exponent, offset


def _parse_label(label):
    assert "-" not in label, f"ASCII minus in {label!r}"
    assert re.fullmatch(rf"{MINUS}?[0-9]+(?:\.[0-9]+)?", label), f"label {label!r} is not a plain number"
    return Decimal(label.replace(MINUS, "-"))


def _check_reconstruction(values, step, tl):
    exponent, offset = _parse_offset(tl.offset)
    for v, label in zip(values, tl.labels):
        back = _parse_label(label) * Decimal(10) ** exponent + offset
        # to a millionth of the step, or to the float's own precision (ranges only a few ulps wide)
        tol = Decimal(float(step)) * Decimal("1e-6") + 2 * Decimal(math.ulp(float(v)))
        assert abs(back - Decimal(float(v))) <= tol, (v, label, tl.offset)


@pytest.mark.parametrize("lo,hi,nbins", RANGES)
def test_locate_table(lo, hi, nbins):
    values, step = locate(lo, hi, nbins)
    a, b = nonsingular(lo, hi)
    assert a < b
    assert values.dtype == np.float64 and values.ndim == 1
    # step = s × 10^k with s in {1, 2, 2.5, 5}
    assert min(abs(_mantissa(step) - s) for s in (1, 2, 2.5, 5)) < 1e-9, step
    # inside the range (ends within 1e-10 of the range), ascending, enough and not too many
    tol = 1e-10 * (b / 2 - a / 2) * 2
    assert np.all(values >= a - tol) and np.all(values <= b + tol), (values, a, b)
    assert np.all(np.diff(values) > 0)
    assert 2 <= len(values) <= max(nbins + 1, 3)
    raw = (b - a) / nbins
    if math.isfinite(raw) and step < raw * (1 - 1e-9):
        # matplotlib's min_n_ticks: only when the smallest nice step >= raw leaves < 2 ticks
        e = math.floor(math.log10(raw))
        nice = min(s * 10.0 ** k for s in (1, 2, 2.5, 5) for k in (e, e + 1) if s * 10.0 ** k >= raw)
        assert math.floor(b / nice) - math.ceil(a / nice) + 1 < 2, (step, nice)
    # exact multiples: each value is the float nearest to k × step (decimal), with consecutive k
    dstep = Decimal(repr(step))
    ks = [round(Decimal(float(v)) / dstep) for v in values]
    assert ks == list(range(ks[0], ks[0] + len(ks)))
    for k, v in zip(ks, values):
        assert float(k * dstep) == v, (k, step, v)
    # labels: distinct, no float noise, U+2212 minus, and they read back as the values
    tl = format_ticks(values, step)
    assert isinstance(tl, TickLabels) and len(tl.labels) == len(values)
    assert len(set(tl.labels)) == len(values), tl.labels
    for v, label in zip(values, tl.labels):
        assert "e" not in label and len(label) <= 12, label
        if "+" not in tl.offset and MINUS not in tl.offset:     # no offset: the label's sign is the value's
            assert label.startswith(MINUS) == (v < 0 and label.strip(f"{MINUS}0.") != ""), (v, label)
    assert "-" not in tl.offset and "e" not in tl.offset
    _check_reconstruction(values, step, tl)


def test_reversed_ranges_give_the_same_ticks():
    for lo, hi, nbins in RANGES:
        v1, s1 = locate(lo, hi, nbins)
        v2, s2 = locate(hi, lo, nbins)
        assert s1 == s2 and np.array_equal(v1, v2)


def test_exact_ties_take_the_step_that_fits():
    values, step = locate(-1e-5, 1e-5, 8)       # exactly 8 steps of 2.5e-6
    assert step == 2.5e-6 and len(values) == 9
    values, step = locate(0.0, 1.0, 4)
    assert step == 0.25 and len(values) == 5


def test_tenth_multiples_are_the_decimal_floats():
    values, step = locate(0.0, 1.0, 10)
    assert step == 0.1
    assert values.tolist() == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
    values, step = locate(-0.7, -0.1, 6)
    assert values.tolist() == [-0.7, -0.6, -0.5, -0.4, -0.3, -0.2, -0.1]


def test_ends_that_are_multiples_are_kept_despite_rounding():
    values, step = locate(0.1 + 0.2, 0.1 + 0.2 + 0.6, 6)      # 0.30000000000000004 .. 0.9000000000000001
    assert step == 0.1
    assert values[0] == 0.3 and values[-1] == 0.9              # 0.3 lies 4e-17 below the range


def test_nonsingular_widens_empty_ranges():
    assert nonsingular(5.0, 5.0) == (4.75, 5.25)
    assert nonsingular(0.0, 0.0) == (-0.05, 0.05)
    assert nonsingular(-2.0, -2.0) == (-2.1, -1.9)
    assert nonsingular(3.0, 1.0) == (1.0, 3.0)
    assert nonsingular(1.0, 1.0 + 1e-16) == (0.95, (1.0 + 1e-16) * 1.05)
    values, step = locate(5.0, 5.0, 5)
    assert np.array_equal(values, locate(4.75, 5.25, 5)[0])


@pytest.mark.parametrize("bad", [(math.nan, 1.0, 5), (0.0, math.inf, 5), (-math.inf, 0.0, 5),
                                 (0.0, 1.0, 0), (0.0, 1.0, -3), (0.0, 1.0, 2.5)])
def test_locate_rejects(bad):
    with pytest.raises(ValueError):
        locate(*bad)


def test_format_rejects_bad_input():
    with pytest.raises(ValueError):
        format_ticks(np.array([0.0, math.nan]), 1.0)
    with pytest.raises(ValueError):
        format_ticks(np.array([0.0, 1.0]), 0.0)
    with pytest.raises(ValueError):
        format_value(1.0, -1.0)
    assert format_ticks(np.array([]), 1.0) == TickLabels([], "")


def test_offset_and_scientific_texts():
    values, step = locate(1e6, 1e6 + 0.001, 5)
    tl = format_ticks(values, step)
    assert tl.offset == "+1×10⁶"
    assert tl.labels[0] == "0.00000" and tl.labels[-1] == "0.00100"
    values, step = locate(0.0, 2e7, 5)
    tl = format_ticks(values, step)
    assert tl.offset == "×10⁷" and tl.labels == ["0.0", "0.5", "1.0", "1.5", "2.0"]
    values, step = locate(0.0, 5e-5, 5)
    assert format_ticks(values, step).offset == "×10⁻⁵"
    values, step = locate(2.5, 2.5 + 1e-8, 4)
    tl = format_ticks(values, step)
    assert tl.offset == "×10⁻⁹+2.5"
    values, step = locate(-1e6 - 0.001, -1e6, 4)
    tl = format_ticks(values, step)
    assert tl.offset.startswith(MINUS)
    _check_reconstruction(values, step, tl)


def test_ordinary_ranges_have_no_offset():
    for lo, hi in [(0, 1), (-5, 5), (0, 1000), (0, 0.001), (1000, 2000), (-99999, 99999)]:
        values, step = locate(lo, hi, 5)
        assert format_ticks(values, step).offset == ""


def test_format_value():
    assert format_value(0.5, 0.25) == "0.50"
    assert format_value(-3.0, 1.0) == MINUS + "3"
    assert format_value(-0.0, 0.1) == "0.0"
    assert format_value(-1e-20, 0.1) == "0.0"
    assert format_value(0.30000000000000004, 0.1) == "0.3"
    assert format_value(2.5e-6, 5e-7) == "2.5×10⁻⁶"
    assert format_value(-1.5e6, 5e5) == MINUS + "1.5×10⁶"
    assert format_value(0.0, 1e-9) == "0"
    assert format_value(math.inf, 1.0) == "∞" and format_value(-math.inf, 1.0) == MINUS + "∞"
    for lo, hi, nbins in [(0, 1, 4), (-5, 5, 10), (0, 1000, 6), (0, 0.001, 5), (-0.3, 0.7, 7)]:
        values, step = locate(lo, hi, nbins)
        texts = [format_value(v, step) for v in values]
        assert texts == format_ticks(values, step).labels
    for lo, hi in [(0, 3e-6), (-2e7, 4e7), (1e-300, 5e-300)]:
        values, step = locate(lo, hi, 6)
        texts = [format_value(v, step) for v in values]
        assert len(set(texts)) == len(texts)
        for v, t in zip(values, texts):
            m = re.fullmatch(rf"({MINUS}?[0-9.]+)(?:×10({SUP}))?", t)
            assert m, t
            back = Decimal(m.group(1).replace(MINUS, "-")) * Decimal(10) ** (
                _superscript_int(m.group(2)) if m.group(2) else 0)
            assert abs(back - Decimal(float(v))) <= Decimal(step) * Decimal("1e-6")


def test_single_tick_labels():
    tl = format_ticks(np.array([0.5]), 0.25)
    assert tl == TickLabels(["0.5"], "")              # as ScalarFormatter: the decimals the tick needs
    tl = format_ticks(np.array([3e-7]), 1e-7)
    assert tl.offset == "×10⁻⁷" and tl.labels == ["3"]


def test_distinct_labels_for_close_values():
    tl = format_ticks(np.array([1.0, 1.0 + 2e-15, 1.0 + 4e-15]), 2e-15)
    assert len(set(tl.labels)) == 3
    _check_reconstruction([1.0, 1.0 + 2e-15, 1.0 + 4e-15], 2e-15, tl)


# -- against matplotlib -----------------------------------------------------------------------

def _random_ranges(seed, count):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        kind = rng.integers(4)
        if kind == 0:            # anywhere, any magnitude
            e = rng.uniform(-250, 250)
            a, b = rng.uniform(-1, 1, 2) * 10.0 ** e
        elif kind == 1:          # offset: small width far from zero
            centre = rng.uniform(-1, 1) * 10.0 ** rng.uniform(-10, 12)
            width = abs(centre) * 10.0 ** rng.uniform(-12, -1)
            a, b = centre, centre + width
        elif kind == 2:          # from zero
            a, b = 0.0, rng.uniform(-1, 1) * 10.0 ** rng.uniform(-8, 10)
        else:                    # ordinary
            a, b = rng.uniform(-1000, 1000, 2)
        if a == b:
            continue
        out.append((float(a), float(b)))
    return out


def _mpl_ticks(lo, hi, nbins):
    from matplotlib.ticker import MaxNLocator
    ticks = MaxNLocator(nbins=nbins, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi)
    a, b = sorted((lo, hi))
    # the ticks matplotlib draws (within 1e-10 of the range), allowing for a few ulps of its float noise
    tol = max(1e-10 * (b - a), 4 * math.ulp(max(abs(a), abs(b))))
    return ticks[(ticks >= a - tol) & (ticks <= b + tol)]


def test_locate_matches_maxnlocator():
    pytest.importorskip("matplotlib")
    checked = 0
    for lo, hi in _random_ranges(1, 300):
        for nbins in range(2, 11):
            expected = _mpl_ticks(lo, hi, nbins)
            values, step = locate(lo, hi, nbins)
            scale = max(float(np.max(np.abs(values))), step)
            assert len(values) == len(expected), (lo, hi, nbins, values, expected)
            np.testing.assert_allclose(values, expected, rtol=0, atol=1e-12 * scale,
                                       err_msg=f"{lo}..{hi} nbins={nbins}")
            checked += 1
    assert checked >= 2000


def test_locate_matches_maxnlocator_on_the_table():
    pytest.importorskip("matplotlib")
    from matplotlib.ticker import MaxNLocator
    ties = compared = 0
    for lo, hi, nbins in RANGES:
        a, b = sorted((lo, hi))
        if max(abs(a), abs(b)) < 1e-280 or not math.isfinite(b - a):
            continue      # matplotlib turns ends below 2.2e-287 into -0.05..0.05; its arange overflows
        if b - a <= 1e-14 * max(abs(a), abs(b)):
            continue      # matplotlib's tick_values widens these by 1e-13 (ticks outside the range)
        assert nonsingular(lo, hi) == MaxNLocator().nonsingular(lo, hi)
        values, step = locate(lo, hi, nbins)
        expected = _mpl_ticks(*nonsingular(lo, hi), nbins)
        tie = abs(step / ((b - a) / nbins) - 1) < 1e-12
        if tie and len(values) != len(expected):
            ties += 1
            continue      # exactly nbins nice steps: matplotlib's float noise may reject the step
        compared += 1
        np.testing.assert_allclose(values, expected, rtol=0, atol=1e-12 * max(np.max(np.abs(values)), step),
                                   err_msg=f"{lo}..{hi} nbins={nbins}")
    assert ties <= 1 and compared >= 35


def _mpl_labels(values, lo, hi):
    from matplotlib.ticker import ScalarFormatter
    formatter = ScalarFormatter()
    formatter.create_dummy_axis()
    formatter.axis.set_view_interval(lo, hi)
    labels = formatter.format_ticks(values)          # set_locs, then each label
    return labels, formatter.get_offset()


@pytest.fixture
def mpl_defaults():
    mpl = pytest.importorskip("matplotlib")
    with mpl.rc_context({"axes.unicode_minus": True}):
        mpl.rcdefaults()
        mpl.rcParams["axes.unicode_minus"] = True
        yield mpl


@pytest.mark.parametrize("lo,hi,nbins", [(0, 1, 5), (0, 1, 4), (0, 1, 10), (-5, 5, 10), (-5, 5, 4),
                                         (0, 1000, 6), (0, 1000, 3), (0, 0.001, 5), (0, 0.001, 8),
                                         (-0.3, 0.7, 7), (-7.3, -2.1, 6), (0.0, 2e-4, 5), (0, 99999, 5)])
def test_labels_match_scalarformatter(mpl_defaults, lo, hi, nbins):
    values, step = locate(lo, hi, nbins)
    expected, expected_offset = _mpl_labels(values, lo, hi)
    tl = format_ticks(values, step)
    assert expected_offset == "" and tl.offset == ""
    assert tl.labels == expected


def test_labels_match_scalarformatter_on_random_ranges(mpl_defaults):
    compared = 0
    for lo, hi in _random_ranges(2, 300):
        for nbins in (3, 5, 8):
            a, b = nonsingular(lo, hi)
            values, step = locate(lo, hi, nbins)
            expected, expected_offset = _mpl_labels(values, a, b)
            tl = format_ticks(values, step)
            if expected_offset == "":
                assert tl.labels == expected and tl.offset == "", (lo, hi, nbins)
            elif re.fullmatch(rf"1e{MINUS}?[0-9]+", expected_offset):     # scale only, no offset
                assert tl.labels == expected, (lo, hi, nbins)
                assert _parse_offset(tl.offset) == (int(expected_offset[2:].replace(MINUS, "-")), 0)
            else:                                                           # with an offset
                _check_reconstruction(values, step, tl)
                assert tl.offset != ""
            compared += 1
    assert compared > 500


def test_offset_value_matches_scalarformatter(mpl_defaults):
    for lo, hi in [(1e6, 1e6 + 0.001), (2.5, 2.5 + 1e-8), (-1e6 - 0.001, -1e6), (123456.78, 123456.79),
                   (999.99, 1000.01), (1e15, 1e15 + 10)]:
        values, step = locate(lo, hi, 5)
        _, expected_offset = _mpl_labels(values, *nonsingular(lo, hi))
        tl = format_ticks(values, step)
        # matplotlib's offset text is "1e−9+2.5" style: compare its offset part with ours
        m = re.search(rf"([+{MINUS}][0-9.]+(?:e{MINUS}?[0-9]+)?)$", expected_offset)
        assert m, expected_offset
        theirs = float(m.group(1).replace(MINUS, "-"))
        assert float(_parse_offset(tl.offset)[1]) == pytest.approx(theirs, rel=1e-12)
