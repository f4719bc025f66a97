"""The text parser's kernels: numbers of XYZ, TXT, CSV and ASC files at disk speed.

``text_pieces`` maps the file and cuts it at line ends into TEXT_CHUNKS
pieces; ``_parse_all`` parses them in parallel, each piece's rows landing at
their place in the output, so the rows keep the file's order whatever the
number of threads. A plain line (numbers of at most 15 digits on Clinger's path, blanks, the
delimiter, CR LF) is read in one pass (``_fast_line``: about half the time
of the careful path, docs/decisions.md); any other line goes to the careful
path below, which a test holds to the same rows.

Every number is the double that Python's ``float`` (and numpy's
``loadtxt``) makes of it, correctly rounded. A decimal m x 10^e with at
most 19 significant digits is read in the kernel: when m < 2^53 and
|e| <= 22 by one exact multiplication or division (Clinger's fast path),
else as a double-double product of m and 10^e (a table made exactly with
Python's integers) whose rounding is kept only when it is certain (the
product's error bound is far from half a unit in the last place: numpy's
``%.18e`` and ``%.17g`` files read this way).  Any other token that may be
a number (nan, inf, more digits, a tie the product cannot settle, a tiny or
huge exponent) is left to ``float``.  The kernel reads a file only when it can read all of it the way
``np.loadtxt`` would: pure ASCII, every data line with the columns it
needs, every needed field a number.  Anything else (a token that is not a
number, a short row, a whitespace-only line in a CSV, a byte outside ASCII,
control characters) sends the file to ``np.loadtxt``, so the refusals stay
loadtxt's, word for word.
"""

import cython
import numpy as np
from cython.parallel import prange

from ..core.tolerances import DD_ERROR_REL

if cython.compiled:
    from cython.cimports.libc.math import NAN, fabs, frexp, ldexp
else:
    from math import fabs, frexp, ldexp
    from math import nan as NAN

    import numpy as _np

OK, FAIL = 0, 1
_OK = cython.declare(cython.int, OK)
_FAIL = cython.declare(cython.int, FAIL)

# delimiters whose lines the one-pass _fast_line leaves to the careful path: blanks (it skips them
# around fields), bytes of a number (it would read them as one) and comment starts (they end the
# data before any split)
FAST_DELIM_REFUSED = " \t+-.0123456789eE#/"

# 10^e for e in [P10_MIN, P10_MAX] as double-doubles (hi, lo), hi + lo within 2^-106 of 10^e; both
# parts stay normal doubles over this range, and the exact powers 10^0..10^22 have lo = 0
P10_MIN, P10_MAX = -290, 290
_P10_MIN = cython.declare(cython.int, P10_MIN)
_P10_MAX = cython.declare(cython.int, P10_MAX)
_DD_ERROR_REL = cython.declare(cython.double, DD_ERROR_REL)
_TWO53 = cython.declare(cython.ulonglong, 2**53)

Bytes = cython.typedef(cython.const[cython.uchar][::1])  # the file's bytes (a read-only map)
Table = cython.typedef(cython.const[cython.double][:, ::1])


def _pow10_table():
    from fractions import Fraction

    rows = []
    for e in range(P10_MIN, P10_MAX + 1):
        x = Fraction(10) ** e
        hi = float(x)  # correctly rounded: Python divides integers exactly rounded
        rows.append((hi, float(x - Fraction(hi))))
    return np.array(rows)


P10 = _pow10_table()


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _split(a: cython.double) -> tuple[cython.double, cython.double]:
    """Veltkamp's split of a into two halves of 26 bits (no fused multiply-add: built without)."""
    c: cython.double = 134217729.0 * a  # 2^27 + 1
    hi: cython.double = c - (c - a)
    return hi, a - hi


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _u64_to_double(m: cython.ulonglong) -> cython.double:
    if not cython.compiled:
        return float(_np.float64(_np.uint64(m)))  # uncompiled, as the C conversion rounds
    return cython.cast(cython.double, m)


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _dd_decimal(m: cython.ulonglong, e10: cython.int, p10: Table) -> tuple[cython.double, cython.bint]:
    """m x 10^e10 (m < 10^19, e10 in the table) correctly rounded, and whether the rounding is certain."""
    hi: cython.double = _u64_to_double(m)
    # exact: |m - hi| < 2^11 (hi <= 10^19 < 2^64 converts back exactly; the difference may wrap below 0)
    lo: cython.double = cython.cast(cython.double, cython.cast(cython.longlong, m - cython.cast(cython.ulonglong, hi)))
    ph: cython.double = p10[e10 - _P10_MIN, 0]
    pl: cython.double = p10[e10 - _P10_MIN, 1]
    p: cython.double = hi * ph
    ah, al = _split(hi)
    bh, bl = _split(ph)
    perr: cython.double = ((ah * bh - p) + ah * bl + al * bh) + al * bl  # hi * ph = p + perr exactly (Dekker)
    q: cython.double = perr + (hi * pl + lo * ph)
    r: cython.double = p + q
    t: cython.double = q - (r - p)  # r + t = p + q exactly (|p| >= |q|)
    if not (ldexp(1.0, -1000) < r < ldexp(1.0, 1000)):
        return r, False  # subnormal, huge or not finite: float decides
    ex: cython.int = 0
    if cython.compiled:
        f: cython.double = frexp(r, cython.address(ex))
    else:
        f, ex = frexp(r)
    half: cython.double = ldexp(1.0, ex - 54)  # half a unit in the last place of r
    if t < 0.0 and f == 0.5:
        half *= 0.5  # below a power of two the doubles are twice as dense
    return r, fabs(t) + _DD_ERROR_REL * r < half


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _sign(buf: Bytes, i: cython.Py_ssize_t, e: cython.Py_ssize_t) -> tuple[cython.bint, cython.Py_ssize_t]:
    """Whether buf[i] is a minus sign, and where the digits start (past a + or a -)."""
    if i < e and (buf[i] == 43 or buf[i] == 45):
        return buf[i] == 45, i + 1
    return False, i


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def _number(buf: Bytes, s: cython.Py_ssize_t, e: cython.Py_ssize_t, p10: Table) -> tuple[cython.double, cython.int]:
    """(value, 0) for the token buf[s:e] on the fast path; (nan, 1) when it is for ``float``, (nan, 2)
    when it cannot be a number."""
    neg, i = _sign(buf, s, e)
    m: cython.ulonglong = 0
    nd: cython.int = 0
    e10: cython.int = 0
    digits: cython.bint = False
    dot: cython.bint = False
    d: cython.int
    while i < e:
        if buf[i] == 46 and not dot:  # the one decimal point
            dot = True
            i += 1
            continue
        if not 48 <= buf[i] <= 57:
            break
        d = buf[i] - 48
        digits = True
        if m > 0 or d > 0:  # leading zeros are not significant digits
            if nd >= 19:
                return NAN, 1
            m = m * 10 + d
            nd += 1
        if dot:
            e10 -= 1
        i += 1
    if not digits:
        return NAN, 1  # nan, inf, or not a number: float decides
    if i < e and (buf[i] == 101 or buf[i] == 69):  # e E
        eneg, i = _sign(buf, i + 1, e)
        if not (i < e and 48 <= buf[i] <= 57):
            return NAN, 2
        x: cython.int = 0
        while i < e and 48 <= buf[i] <= 57:
            if x < 100000:
                x = x * 10 + (buf[i] - 48)
            i += 1
        e10 += -x if eneg else x
    if i != e:
        return NAN, 2
    if m == 0:
        return (-1.0 if neg else 1.0) * 0.0, 0  # -0.0 for a minus sign
    v: cython.double
    if m <= _TWO53 and -22 <= e10 <= 22:  # Clinger: one correctly rounded operation
        if e10 >= 0:
            v = _u64_to_double(m) * p10[e10 - _P10_MIN, 0]
        else:
            v = _u64_to_double(m) / p10[-e10 - _P10_MIN, 0]
        return (-v if neg else v), 0
    if not _P10_MIN <= e10 <= _P10_MAX:
        return NAN, 1
    v, certain = _dd_decimal(m, e10, p10)
    if not certain:
        return NAN, 1
    return (-v if neg else v), 0


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _take(
    buf: Bytes,
    s: cython.Py_ssize_t,
    e: cython.Py_ssize_t,
    k: cython.Py_ssize_t,
    flat: cython.double[::1],
    slow: cython.longlong[:, :, ::1],
    c: cython.Py_ssize_t,
    ns: cython.Py_ssize_t,
    p10: Table,
) -> cython.Py_ssize_t:
    """The token buf[s:e] into flat[k], or (for ``float``) into piece c's slow list; returns the slow
    count, -1 when the token cannot be a number or the list is full."""
    v, code = _number(buf, s, e, p10)
    if code == 2:
        return -1
    if code == 1:
        if ns >= slow.shape[1]:
            return -1
        slow[c, ns, 0], slow[c, ns, 1], slow[c, ns, 2] = s, e, k
        ns += 1
    flat[k] = v
    return ns


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _is_space(c: cython.uchar) -> cython.bint:
    return c == 32 or c == 9


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _fast_number(
    buf: Bytes, p: cython.Py_ssize_t, end: cython.Py_ssize_t, p10: Table
) -> tuple[cython.double, cython.Py_ssize_t]:
    """The plain decimal at buf[p:] (sign, at most 15 digits, one point, an exponent that keeps it on
    Clinger's path) in one pass, as _number computes it: (value, end of the token), or (nan, -1)
    for anything else (the line is then left to _parse_piece's careful path)."""
    neg, p = _sign(buf, p, end)
    m: cython.longlong = 0
    s: cython.Py_ssize_t = p
    while p < end and 48 <= buf[p] <= 57:  # the integer part (m may wrap past 15 digits: refused below)
        m = cython.cast(cython.longlong, cython.cast(cython.ulonglong, m) * 10 + (buf[p] - 48))
        p += 1
    nd: cython.Py_ssize_t = p - s
    e10: cython.Py_ssize_t = 0
    if p < end and buf[p] == 46:  # the decimal point
        p += 1
        s = p
        while p < end and 48 <= buf[p] <= 57:
            m = cython.cast(cython.longlong, cython.cast(cython.ulonglong, m) * 10 + (buf[p] - 48))
            p += 1
        e10 = s - p
        nd -= e10
    if nd == 0 or nd > 15:  # no digit, or perhaps more than 15 significant ones (m may have wrapped)
        return NAN, -1
    if p < end and (buf[p] == 101 or buf[p] == 69):  # e E
        eneg, p = _sign(buf, p + 1, end)
        x: cython.Py_ssize_t = 0
        nx: cython.int = 0
        while p < end and 48 <= buf[p] <= 57 and nx < 4:
            x = x * 10 + (buf[p] - 48)
            nx += 1
            p += 1
        if nx == 0 or nx == 4:
            return NAN, -1
        e10 += -x if eneg else x
    if m == 0:
        return (-1.0 if neg else 1.0) * 0.0, p  # -0.0 for a minus sign
    if not -22 <= e10 <= 22:
        return NAN, -1
    v: cython.double
    if e10 >= 0:
        v = cython.cast(cython.double, m) * p10[e10 - _P10_MIN, 0]
    else:
        v = cython.cast(cython.double, m) / p10[-e10 - _P10_MIN, 0]
    return (-v if neg else v), p


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def _fast_line(
    buf: Bytes,
    pos: cython.Py_ssize_t,
    end: cython.Py_ssize_t,
    delim: cython.int,
    which: cython.longlong[::1],
    flat: cython.double[::1],
    row: cython.Py_ssize_t,
    p10: Table,
) -> cython.Py_ssize_t:
    """The line at buf[pos:] in one pass when it is plain (numbers, blanks, ``delim``, CR LF): its
    needed fields into flat[3 * row:], and where the next line starts; -1 (flat untouched where it
    matters: the careful path writes the row again) for any other line: a comment, a blank line,
    a short row, a byte or a number the fast pass does not take."""
    need: cython.Py_ssize_t = which.shape[0]
    field: cython.Py_ssize_t = 0
    got: cython.int = 0
    p: cython.Py_ssize_t = pos
    b: cython.int
    while True:
        while p < end and (buf[p] == 32 or buf[p] == 9):
            p += 1
        if delim == 0 and (p >= end or buf[p] == 10 or buf[p] == 13):
            break
        if field < need and which[field] >= 0:
            v, q = _fast_number(buf, p, end, p10)
            if q < 0:
                return -1
            flat[row * 3 + which[field]] = v
            got += 1
            p = q
        else:  # a field not read: any plain bytes
            while p < end:
                b = buf[p]
                if b == 32 or b == 9 or b == 10 or b == 13 or b == delim:
                    break
                if not (48 <= b <= 57 or b == 46 or b == 43 or b == 45 or b == 101 or b == 69):
                    return -1
                p += 1
        field += 1
        if delim != 0:
            while p < end and (buf[p] == 32 or buf[p] == 9):
                p += 1
            if p < end and buf[p] == delim:
                p += 1
                continue
            break
        if p < end and not (buf[p] == 32 or buf[p] == 9 or buf[p] == 10 or buf[p] == 13):
            return -1  # a number run into other bytes
    if got < 3:
        return -1
    if p >= end:
        return end
    if buf[p] == 10:
        return p + 1
    if buf[p] == 13 and (p + 1 == end or buf[p + 1] == 10):
        return min(end, p + 2)
    return -1


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _parse_piece(
    buf: Bytes,
    start: cython.Py_ssize_t,
    end: cython.Py_ssize_t,
    delim: cython.int,
    which: cython.longlong[::1],
    flat: cython.double[::1],
    row0: cython.Py_ssize_t,
    slow: cython.longlong[:, :, ::1],
    c: cython.Py_ssize_t,
    p10: Table,
    fast: cython.bint,
) -> tuple[cython.Py_ssize_t, cython.Py_ssize_t, cython.int]:
    """Parse the lines of buf[start:end] into flat (rows of 3) from row row0; the tokens for ``float`` go to
    slow[c] as (start, end, flat index). Returns (rows, slow tokens, status). With ``fast``, each line is
    first offered to _fast_line, the careful path reading only the lines it declines."""
    need: cython.Py_ssize_t = which.shape[0]
    row: cython.Py_ssize_t = row0
    ns: cython.Py_ssize_t = 0
    pos: cython.Py_ssize_t = start
    i: cython.Py_ssize_t
    b: cython.int
    while pos < end:
        if fast:
            nxt = _fast_line(buf, pos, end, delim, which, flat, row, p10)
            if nxt >= 0:
                row += 1
                pos = nxt
                continue
        le: cython.Py_ssize_t = pos
        while le < end and buf[le] != 10:
            le += 1
        nxt = le + 1
        if le > pos and buf[le - 1] == 13:  # CRLF
            le -= 1
        ce: cython.Py_ssize_t = pos  # the comment starts at # or //
        while ce < le:
            b = buf[ce]
            if b == 35 or (b == 47 and ce + 1 < le and buf[ce + 1] == 47):
                break
            if b >= 128 or (b < 32 and b != 9):
                return row - row0, ns, _FAIL
            ce += 1
        for i in range(ce, le):  # a comment is text too: loadtxt decodes it
            if buf[i] >= 128:
                return row - row0, ns, _FAIL
        field: cython.Py_ssize_t = 0
        got: cython.int = 0
        p: cython.Py_ssize_t = pos
        if delim == 0:
            while True:
                while p < ce and _is_space(buf[p]):
                    p += 1
                if p >= ce:
                    break
                s = p
                while p < ce and not _is_space(buf[p]):
                    p += 1
                if field < need and which[field] >= 0:
                    ns = _take(buf, s, p, row * 3 + which[field], flat, slow, c, ns, p10)
                    if ns < 0:
                        return row - row0, 0, _FAIL
                    got += 1
                field += 1
            if field == 0:
                pos = nxt
                continue  # a blank or comment line
        else:
            if ce == pos:
                pos = nxt
                continue  # an empty or comment line (whitespace alone is a field loadtxt refuses)
            while True:
                s = p
                while p < ce and buf[p] != delim:
                    p += 1
                f0: cython.Py_ssize_t = s
                f1: cython.Py_ssize_t = p
                while f0 < f1 and _is_space(buf[f0]):
                    f0 += 1
                while f1 > f0 and _is_space(buf[f1 - 1]):
                    f1 -= 1
                if field < need and which[field] >= 0:
                    ns = _take(buf, f0, f1, row * 3 + which[field], flat, slow, c, ns, p10) if f1 > f0 else -1
                    if ns < 0:
                        return row - row0, 0, _FAIL
                    got += 1
                field += 1
                if p >= ce:
                    break
                p += 1  # past the delimiter
        if got < 3:
            return row - row0, ns, _FAIL
        row += 1
        pos = nxt
    return row - row0, ns, _OK


@cython.ccall
def _count_lines(buf: Bytes, cuts: cython.longlong[::1], counts: cython.longlong[::1]) -> cython.void:
    c: cython.Py_ssize_t
    i: cython.Py_ssize_t
    for c in prange(cuts.shape[0] - 1, nogil=True, schedule="static"):
        n: cython.Py_ssize_t = 0
        for i in range(cuts[c], cuts[c + 1]):
            if buf[i] == 10:
                n = n + 1
        counts[c] = n + 1


@cython.ccall
def _parse_all(
    buf: Bytes,
    cuts: cython.longlong[::1],
    first: cython.longlong[::1],
    delim: cython.int,
    which: cython.longlong[::1],
    flat: cython.double[::1],
    rows: cython.longlong[::1],
    nslow: cython.longlong[::1],
    status: cython.longlong[::1],
    slow: cython.longlong[:, :, ::1],
    p10: Table,
    fast: cython.bint,
) -> cython.void:
    c: cython.Py_ssize_t
    for c in prange(cuts.shape[0] - 1, nogil=True, schedule="dynamic"):
        rows[c], nslow[c], status[c] = _parse_piece(
            buf, cuts[c], cuts[c + 1], delim, which, flat, first[c], slow, c, p10, fast
        )


@cython.ccall
def _pack(out: cython.double[:, ::1], first: cython.longlong[::1], rows: cython.longlong[::1]) -> cython.Py_ssize_t:
    """Move each piece's rows down to follow the previous piece's (in place, in order)."""
    k: cython.Py_ssize_t = 0
    c: cython.Py_ssize_t
    r: cython.Py_ssize_t
    for c in range(first.shape[0]):
        for r in range(first[c], first[c] + rows[c]):
            if k != r:
                out[k, 0], out[k, 1], out[k, 2] = out[r, 0], out[r, 1], out[r, 2]
            k += 1
    return k
