"""The fast text reader reads exactly what np.loadtxt reads, and leaves to it every file it cannot."""

from decimal import Decimal

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scanmesh.io import text_parse as read_text
from scanmesh.io.load import read_cloud
from scanmesh.io.text import text_layout
from scanmesh.io.text_pieces import _parse_range, parse, parse_chunks


def _loadtxt(path, delim):
    try:
        return np.loadtxt(path, delimiter=delim, usecols=(0, 1, 2), comments=("#", "//"), ndmin=2, encoding="utf-8-sig")
    except (ValueError, IndexError, UnicodeDecodeError):
        return None


def _same(got, ref):
    """Both refused, or the same doubles bit for bit (signs of zeros and NaNs included)."""
    if ref is None:
        return got is None
    return got is None or (
        got.shape == ref.shape
        and np.array_equal(got, ref, equal_nan=True)
        and np.array_equal(np.signbit(got), np.signbit(ref))
    )


CASES = [
    "1,2,3\n   \n",  # whitespace alone is a CSV field loadtxt refuses
    "1 2 3\n   \n\t\n",
    "1,2,3\r\n\r\n4,5,6\r\n",
    "1, 2 ,3\n",
    "1,2,3 # x\n",
    "1,2,3# x\n  # x\n",
    "1,,2,3\n",
    "1 2\n",
    "1 2 3\n4 5\n",
    "nan 2 inf\nNaN -0 -Inf\n",
    "1_0 2 3\n",  # Python's float takes 1_0; loadtxt does not
    "0x10 2 3\n",
    "1.5f 2 3\n",
    "1 2 3 abc\n",
    "1,2,3,\n",
    "1 2 3 // c\n",
    "1/2 2 3\n",
    ".5 5. -.0\n",
    "1e400 1e-400 3\n",
    "  1 2 3  \n",
    "0.1 0.2 0.3\n-1.7976931348623157e308 4.9e-324 123456789012345678901234\n",
    "1 2 3",
    "\n\n1 2 3\n\n",
    "# c\n1 2 3 # \u00e9\n",
    "1 2 3\n1 2 3\x00\n",
]


@pytest.mark.parametrize("text", CASES)
def test_reads_what_loadtxt_reads(tmp_path, text):
    p = tmp_path / "c.txt"
    p.write_bytes(text.encode("utf-8"))
    delim = "," if "," in text else None
    got = parse(p, 0, delim, (0, 1, 2))
    assert _same(got, _loadtxt(p, delim))


def test_the_fast_path_is_taken_and_exact(tmp_path):
    rng = np.random.default_rng(0)
    a = rng.normal(0, 100, (50000, 3)) * 10.0 ** rng.integers(-9, 9, (50000, 3))
    a[::1000, 0] = np.pi * 1e30  # a few tokens off the fast path (float() reads them)
    for fmt, delim in (("%.6f", ","), ("%.9g", None), ("%.15g", ";")):
        p = tmp_path / "r.txt"
        np.savetxt(p, a, fmt=fmt, delimiter=delim or " ")
        got = parse(p, 0, delim, (0, 1, 2))
        assert got is not None, fmt
        assert np.array_equal(got, _loadtxt(p, delim)), fmt
    # 17 and 19 significant digits (numpy's default %.18e) take the double-double path
    for fmt in ("%.17g", "%.18e"):
        np.savetxt(p, a, fmt=fmt)
        got = parse(p, 0, None, (0, 1, 2))
        assert got is not None, fmt
        assert np.array_equal(got, _loadtxt(p, None)) and np.array_equal(read_cloud(p), got), fmt
    # more than 19 significant digits everywhere: more than float() should read one by one
    np.savetxt(p, a, fmt="%.21e")
    assert parse(p, 0, None, (0, 1, 2)) is None and np.array_equal(read_cloud(p), _loadtxt(p, None))


def _kernel_number(b, p10):
    return read_text._number(b, 0, b.shape[0], p10)


def _halfway(d):
    """The exact decimal halfway between the double d and the next one up (a tie to round)."""
    return str((Decimal(d) + Decimal(float(np.nextafter(d, np.inf)))) / 2)


@settings(max_examples=400, deadline=None)
@given(
    st.one_of(
        st.floats(allow_nan=False, allow_infinity=False).map(lambda d: "%.17g" % d),
        st.floats(allow_nan=False, allow_infinity=False).map(lambda d: "%.18e" % d),
        st.floats(allow_nan=False, allow_infinity=False).map(repr),
        st.builds(lambda m, e: f"{m}e{e}", st.integers(10**15, 10**19 - 1), st.integers(-330, 330)),
        st.builds(lambda m, e: f"-{m}e{e}", st.integers(1, 10**19 - 1), st.integers(-40, 40)),
        st.floats(min_value=1e-280, max_value=1e280).map(_halfway),
    )
)
def test_every_number_the_kernel_reads_is_pythons_float(token):
    """What the kernel reads itself (code 0) is float(token) bit for bit; ties and the rest go to float."""
    v, code = _kernel_number(np.frombuffer(token.encode(), np.uint8), read_text.P10)
    assert code in (0, 1)
    if code == 0:
        ref = float(token)
        assert v == ref and np.signbit(v) == np.signbit(ref), (token, v, ref)


def test_the_double_double_path_leaves_ties_to_float():
    # 2^53 + 1 lies halfway between two doubles: only float (round half to even) may decide
    for token in ("9007199254740993", "9007199254740993e0", _halfway(0.1), _halfway(1e200)):
        assert _kernel_number(np.frombuffer(token.encode(), np.uint8), read_text.P10)[1] == 1, token
    for token in ("18014398509481985", "0.30000000000000004", "1.234567890123456789e-200"):
        v, code = _kernel_number(np.frombuffer(token.encode(), np.uint8), read_text.P10)
        assert code == 0 and v == float(token), token


def test_header_columns_and_windows(tmp_path):
    rng = np.random.default_rng(1)
    a = np.round(rng.uniform(-50, 50, (30000, 4)), 4)
    p = tmp_path / "h.csv"
    p.write_text("\ufeffid,Z,x,y\n" + "".join(f"{r[0]},{r[1]},{r[2]},{r[3]}\n" for r in a))
    skip, delim, cols = text_layout(p)
    assert (skip, delim, cols) == (1, ",", (2, 3, 1))
    whole = parse(p, skip, delim, cols)
    assert np.array_equal(whole, a[:, [2, 3, 1]])
    assert np.array_equal(read_cloud(p), whole)
    windows = list(parse_chunks(p, skip, delim, cols, 10000))
    assert len(windows) > 10 and np.array_equal(np.concatenate(windows), whole)


@settings(max_examples=150, deadline=4000, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    st.lists(
        st.sampled_from(
            ["1", "2.5", "-3e2", "nan", "-inf", "x", ",", " ", "\t", "\n", "\r\n", "#", "//", "1e999", ".", "+", "0"]
        ),
        max_size=60,
    ),
    st.sampled_from([None, ","]),
)
def test_fuzz_against_loadtxt(tmp_path, tokens, delim):
    p = tmp_path / "t.txt"
    p.write_text("".join(tokens))
    assert _same(parse(p, 0, delim, (0, 1, 2)), _loadtxt(p, delim))


def _both_ways(text, delim, cols=(0, 1, 2)):
    buf = text.encode("latin-1")
    return [_parse_range(buf, 0, len(buf), delim, cols, fast) for fast in (True, False)]


FIELDS = [
    "1",
    "-2.5",
    "3e2",
    "4E-3",
    "0",
    "-0",
    "+0.0",
    ".5",
    "5.",
    "-.0",
    "007",
    "1e22",
    "7e23",
    "9e-23",
    "123456.7e-9",
    "91399620.84340797",
]
HOSTILE = ["1e", "1.2.3", "+", "12345678901234567", "1e400", "x", "#c", "//c", "/", "\x00", "\xe9", "", "1e0001"]
LINES = st.builds(
    lambda fields, sep, end: sep.join(fields) + end,
    st.lists(st.sampled_from(FIELDS) | st.sampled_from(HOSTILE), max_size=5),
    st.sampled_from([" ", "\t", "  ", ",", ", ", ";", " ,"]),
    st.sampled_from(["\n", "\r\n", "\r", "", " \n", "# c\n", "\r \n"]),
)


@settings(max_examples=400, deadline=None)
@given(
    st.lists(LINES, max_size=8).map("".join),
    st.sampled_from([None, ",", ";"]),
    st.sampled_from([(0, 1, 2), (2, 0, 1), (1, 3, 0)]),
)
def test_one_pass_lines_read_what_the_careful_path_reads(text, delim, cols):
    """_fast_line takes a line only when it reads it as _parse_piece's careful path does: the same
    rows bit for bit (signed zeros included) or the same refusal, on plain and hostile lines alike."""
    fast, careful = _both_ways(text, delim, cols)
    assert (fast is None) == (careful is None)
    if fast is not None:
        assert fast.shape == careful.shape and np.array_equal(fast, careful, equal_nan=True)
        assert np.array_equal(np.signbit(fast), np.signbit(careful))


def test_the_one_pass_takes_plain_lines():
    """Plain lines are read by _fast_line (rows written without the careful path), the rest declined."""
    which = np.array([0, 1, 2], np.int64)
    for line, delim, taken in [
        ("1.5 -2 3e2\n", 0, True),
        ("  1\t2 3  \r\n", 0, True),
        ("1, 2 ,3,abc\n", ord(","), False),
        ("1,2,3,4\n", ord(","), True),
        ("1 2 3 # c\n", 0, False),
        ("1 2\n", 0, False),
        ("\n", 0, False),
        ("1 2 12345678901234567\n", 0, False),
    ]:
        buf = np.frombuffer(line.encode(), np.uint8)
        flat = np.full(3, np.nan)
        nxt = read_text._fast_line(buf, 0, len(buf), delim, which, flat, 0, read_text.P10)
        assert (nxt == len(buf)) == taken, line
        if taken:
            assert np.array_equal(
                flat, np.loadtxt([line], delimiter=chr(delim) if delim else None, usecols=(0, 1, 2))
            ), line
