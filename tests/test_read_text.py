"""The fast text reader reads exactly what np.loadtxt reads, and leaves to it every file it cannot."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scanmesh.read import _text_layout, read_cloud
from scanmesh.read_text import parse, parse_chunks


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
    # 17 significant digits everywhere: more than float() should read one by one, so loadtxt reads it
    np.savetxt(p, a, fmt="%.17g")
    assert parse(p, 0, None, (0, 1, 2)) is None and np.array_equal(read_cloud(p), _loadtxt(p, None))


def test_header_columns_and_windows(tmp_path):
    rng = np.random.default_rng(1)
    a = np.round(rng.uniform(-50, 50, (30000, 4)), 4)
    p = tmp_path / "h.csv"
    p.write_text("\ufeffid,Z,x,y\n" + "".join(f"{r[0]},{r[1]},{r[2]},{r[3]}\n" for r in a))
    skip, delim, cols = _text_layout(p)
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
