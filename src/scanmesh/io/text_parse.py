"""The text parser: numbers of XYZ, TXT, CSV and ASC files at disk speed.

The file is mapped and cut at line ends into TEXT_CHUNKS pieces, parsed in
parallel by one numba kernel; each piece's rows land at their place in the
output, so the rows keep the file's order whatever the number of threads.
A plain line (numbers of at most 15 digits on Clinger's path, blanks, the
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

import math
import mmap

import numpy as np
from numba import njit, prange

from ..core.tolerances import DD_ERROR_REL, NUMBA_OPTS, TEXT_CHUNK_BYTES, TEXT_CHUNKS, TEXT_SLOW_TOKENS

_SLOW_CHARS = frozenset("0123456789+-.eEnNaAiIfFtTyY")

OK, FAIL = 0, 1

# delimiters whose lines the one-pass _fast_line leaves to the careful path: blanks (it skips them
# around fields), bytes of a number (it would read them as one) and comment starts (they end the
# data before any split)
FAST_DELIM_REFUSED = " \t+-.0123456789eE#/"

# 10^e for e in [P10_MIN, P10_MAX] as double-doubles (hi, lo), hi + lo within 2^-106 of 10^e; both
# parts stay normal doubles over this range, and the exact powers 10^0..10^22 have lo = 0
P10_MIN, P10_MAX = -290, 290


def _pow10_table():
    from fractions import Fraction

    rows = []
    for e in range(P10_MIN, P10_MAX + 1):
        x = Fraction(10) ** e
        hi = float(x)  # correctly rounded: Python divides integers exactly rounded
        rows.append((hi, float(x - Fraction(hi))))
    return np.array(rows)


P10 = _pow10_table()


@njit(**NUMBA_OPTS)
def _split(a):
    """Veltkamp's split of a into two halves of 26 bits (no fma in numba)."""
    c = 134217729.0 * a  # 2^27 + 1
    hi = c - (c - a)
    return hi, a - hi


@njit(**NUMBA_OPTS)
def _dd_decimal(m, e10, p10):
    """m x 10^e10 (m < 10^19, e10 in the table) correctly rounded, and whether the rounding is certain."""
    hi = np.float64(m)
    lo = np.float64(np.int64(m - np.uint64(hi)))  # exact: |m - hi| < 2^11
    ph, pl = p10[e10 - P10_MIN, 0], p10[e10 - P10_MIN, 1]
    p = hi * ph
    ah, al = _split(hi)
    bh, bl = _split(ph)
    perr = ((ah * bh - p) + ah * bl + al * bh) + al * bl  # hi * ph = p + perr exactly (Dekker)
    q = perr + (hi * pl + lo * ph)
    r = p + q
    t = q - (r - p)  # r + t = p + q exactly (|p| >= |q|)
    if not (2.0**-1000 < r < 2.0**1000):
        return r, False  # subnormal, huge or not finite: float decides
    f, ex = math.frexp(r)
    half = 2.0 ** (ex - 54)  # half a unit in the last place of r
    if t < 0.0 and f == 0.5:
        half *= 0.5  # below a power of two the doubles are twice as dense
    return r, abs(t) + DD_ERROR_REL * r < half


@njit(**NUMBA_OPTS)
def _sign(buf, i, e):
    """Whether buf[i] is a minus sign, and where the digits start (past a + or a -)."""
    if i < e and (buf[i] == 43 or buf[i] == 45):
        return buf[i] == 45, i + 1
    return False, i


@njit(**NUMBA_OPTS)
def _number(buf, s, e, p10):
    """(value, 0) for the token buf[s:e] on the fast path; (nan, 1) when it is for ``float``, (nan, 2)
    when it cannot be a number."""
    neg, i = _sign(buf, s, e)
    m = np.uint64(0)
    nd = 0
    e10 = 0
    digits = False
    dot = False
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
                return np.nan, 1
            m = m * np.uint64(10) + np.uint64(d)
            nd += 1
        if dot:
            e10 -= 1
        i += 1
    if not digits:
        return np.nan, 1  # nan, inf, or not a number: float decides
    if i < e and (buf[i] == 101 or buf[i] == 69):  # e E
        eneg, i = _sign(buf, i + 1, e)
        if not (i < e and 48 <= buf[i] <= 57):
            return np.nan, 2
        x = 0
        while i < e and 48 <= buf[i] <= 57:
            if x < 100000:
                x = x * 10 + (buf[i] - 48)
            i += 1
        e10 += -x if eneg else x
    if i != e:
        return np.nan, 2
    if m == 0:
        return -0.0 if neg else 0.0, 0
    if m <= np.uint64(2**53) and -22 <= e10 <= 22:  # Clinger: one correctly rounded operation
        v = np.float64(m) * p10[e10 - P10_MIN, 0] if e10 >= 0 else np.float64(m) / p10[-e10 - P10_MIN, 0]
        return -v if neg else v, 0
    if not P10_MIN <= e10 <= P10_MAX:
        return np.nan, 1
    v, certain = _dd_decimal(m, e10, p10)
    if not certain:
        return np.nan, 1
    return -v if neg else v, 0


@njit(**NUMBA_OPTS)
def _take(buf, s, e, k, flat, slow, c, ns, p10):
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


@njit(**NUMBA_OPTS)
def _is_space(c):
    return c == 32 or c == 9


@njit(**NUMBA_OPTS)
def _fast_number(buf, p, end, p10):
    """The plain decimal at buf[p:] (sign, at most 15 digits, one point, an exponent that keeps it on
    Clinger's path) in one pass, as _number computes it: (value, end of the token), or (nan, -1)
    for anything else (the line is then left to _parse_piece's careful path)."""
    neg, p = _sign(buf, p, end)
    m = 0
    s = p
    while p < end and 48 <= buf[p] <= 57:  # the integer part
        m = m * 10 + (np.int64(buf[p]) - 48)
        p += 1
    nd = p - s
    e10 = 0
    if p < end and buf[p] == 46:  # the decimal point
        p += 1
        s = p
        while p < end and 48 <= buf[p] <= 57:
            m = m * 10 + (np.int64(buf[p]) - 48)
            p += 1
        e10 = s - p
        nd -= e10
    if nd == 0 or nd > 15:  # no digit, or perhaps more than 15 significant ones (m may have wrapped)
        return np.nan, -1
    if p < end and (buf[p] == 101 or buf[p] == 69):  # e E
        eneg, p = _sign(buf, p + 1, end)
        x = 0
        nx = 0
        while p < end and 48 <= buf[p] <= 57 and nx < 4:
            x = x * 10 + (np.int64(buf[p]) - 48)
            nx += 1
            p += 1
        if nx == 0 or nx == 4:
            return np.nan, -1
        e10 += -x if eneg else x
    if m == 0:
        return -0.0 if neg else 0.0, p
    if not -22 <= e10 <= 22:
        return np.nan, -1
    v = np.float64(m) * p10[e10 - P10_MIN, 0] if e10 >= 0 else np.float64(m) / p10[-e10 - P10_MIN, 0]
    return -v if neg else v, p


@njit(**NUMBA_OPTS)
def _fast_line(buf, pos, end, delim, which, flat, row, p10):
    """The line at buf[pos:] in one pass when it is plain (numbers, blanks, ``delim``, CR LF): its
    needed fields into flat[3 * row:], and where the next line starts; -1 (flat untouched where it
    matters: the careful path writes the row again) for any other line: a comment, a blank line,
    a short row, a byte or a number the fast pass does not take."""
    need = which.shape[0]
    field = 0
    got = 0
    p = pos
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


@njit(**NUMBA_OPTS)
def _parse_piece(buf, start, end, delim, which, flat, row0, slow, c, p10, fast):
    """Parse the lines of buf[start:end] into flat (rows of 3) from row row0; the tokens for ``float`` go to
    slow[c] as (start, end, flat index). Returns (rows, slow tokens, status). With ``fast``, each line is
    first offered to _fast_line, the careful path reading only the lines it declines."""
    need = which.shape[0]
    row = row0
    ns = 0
    pos = start
    while pos < end:
        if fast:
            nxt = _fast_line(buf, pos, end, delim, which, flat, row, p10)
            if nxt >= 0:
                row += 1
                pos = nxt
                continue
        le = pos
        while le < end and buf[le] != 10:
            le += 1
        nxt = le + 1
        if le > pos and buf[le - 1] == 13:  # CRLF
            le -= 1
        ce = pos  # the comment starts at # or //
        while ce < le:
            b = buf[ce]
            if b == 35 or (b == 47 and ce + 1 < le and buf[ce + 1] == 47):
                break
            if b >= 128 or (b < 32 and b != 9):
                return row - row0, ns, FAIL
            ce += 1
        for i in range(ce, le):  # a comment is text too: loadtxt decodes it
            if buf[i] >= 128:
                return row - row0, ns, FAIL
        field = 0
        got = 0
        p = pos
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
                        return row - row0, 0, FAIL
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
                f0, f1 = s, p
                while f0 < f1 and _is_space(buf[f0]):
                    f0 += 1
                while f1 > f0 and _is_space(buf[f1 - 1]):
                    f1 -= 1
                if field < need and which[field] >= 0:
                    ns = _take(buf, f0, f1, row * 3 + which[field], flat, slow, c, ns, p10) if f1 > f0 else -1
                    if ns < 0:
                        return row - row0, 0, FAIL
                    got += 1
                field += 1
                if p >= ce:
                    break
                p += 1  # past the delimiter
        if got < 3:
            return row - row0, ns, FAIL
        row += 1
        pos = nxt
    return row - row0, ns, OK


@njit(parallel=True, **NUMBA_OPTS)
def _count_lines(buf, cuts, counts):
    for c in prange(cuts.shape[0] - 1):
        n = 0
        for i in range(cuts[c], cuts[c + 1]):
            if buf[i] == 10:
                n += 1
        counts[c] = n + 1


@njit(parallel=True, **NUMBA_OPTS)
def _parse_all(buf, cuts, first, delim, which, flat, rows, nslow, status, slow, p10, fast):
    for c in prange(cuts.shape[0] - 1):
        rows[c], nslow[c], status[c] = _parse_piece(
            buf, cuts[c], cuts[c + 1], delim, which, flat, first[c], slow, c, p10, fast
        )


@njit(**NUMBA_OPTS)
def _pack(out, first, rows):
    """Move each piece's rows down to follow the previous piece's (in place, in order)."""
    k = 0
    for c in range(first.shape[0]):
        for r in range(first[c], first[c] + rows[c]):
            if k != r:
                out[k, 0], out[k, 1], out[k, 2] = out[r, 0], out[r, 1], out[r, 2]
            k += 1
    return k


def parse(path, skip, delim, cols):
    """The x, y, z columns ``cols`` of the text cloud at ``path`` after ``skip`` lines, split on
    ``delim`` (None: whitespace) as (N, 3) float64; None when the fast reader cannot read the file
    the way np.loadtxt would (the caller then asks loadtxt)."""
    with open(path, "rb") as fh:
        try:
            mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        except ValueError:  # an empty file cannot be mapped
            return None
    try:
        return _parse_range(mm, _body(mm, skip), len(mm), delim, cols)
    finally:
        mm.close()


def parse_chunks(path, skip, delim, cols, chunk_bytes):
    """``parse`` about ``chunk_bytes`` at a time, read (not mapped: a mapped file's pages would count
    as the reader's memory) and cut at line ends, for a reader that streams; raises ValueError at
    the first window the fast reader cannot read."""
    with open(path, "rb") as fh:
        head = fh.read(chunk_bytes)
        start = _body(head, skip) if head else 0
        carry, at = head[start:], start
        more = head
        while more:
            more = fh.read(chunk_bytes)
            block = carry + more
            end = len(block) if not more else block.rfind(b"\n") + 1
            if end == 0:  # no line end in a whole window: read on
                carry = block
                continue
            out = _parse_range(block, 0, end, delim, cols)
            if out is None:
                raise ValueError(f"a line it cannot read between bytes {at:,} and {at + end:,}")
            yield out
            carry, at = block[end:], at + end


def _body(mm, skip):
    """Where the data lines start: past a UTF-8 byte-order mark and ``skip`` lines."""
    n = len(mm)
    start = 3 if mm[:3] == b"\xef\xbb\xbf" else 0
    for _ in range(skip):
        i = mm.find(b"\n", start)
        start = n if i < 0 else i + 1
    return start


def _parse_range(mm, start, n, delim, cols, fast=True):
    """Parse the lines of mm[start:n] (in pieces, in parallel); None when the fast reader cannot.
    ``fast=False`` reads every line the careful way (the tests compare the two)."""
    buf = np.frombuffer(mm, np.uint8)
    k = int(max(1, min(TEXT_CHUNKS, (n - start) // TEXT_CHUNK_BYTES)))
    cuts = [start]
    for c in range(1, k):
        i = mm.find(b"\n", max(cuts[-1], start + (n - start) * c // k), n)
        cuts.append(n if i < 0 else i + 1)
    cuts.append(n)
    cuts = np.array(cuts, np.int64)
    counts = np.empty(k, np.int64)
    _count_lines(buf, cuts, counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    which = np.full(max(cols) + 1, -1, np.int64)
    for j, col in enumerate(cols):
        which[col] = j
    out = np.empty((int(counts.sum()), 3))
    rows, nslow, status = np.empty(k, np.int64), np.empty(k, np.int64), np.empty(k, np.int64)
    slow = np.empty((k, TEXT_SLOW_TOKENS, 3), np.int64)
    flat = out.reshape(-1)
    fast = fast and (delim is None or delim not in FAST_DELIM_REFUSED)
    code = 0 if delim is None else ord(delim)
    _parse_all(buf, cuts, first, code, which, flat, rows, nslow, status, slow, P10, fast)
    del buf
    if (status != OK).any():
        return None
    for c in range(k):
        for s, e, at in slow[c, : nslow[c]].tolist():
            token = mm[s:e].decode("ascii")
            if not set(token) <= _SLOW_CHARS:
                return None
            try:
                flat[at] = float(token)
            except ValueError:
                return None
    used = _pack(out, first, rows)
    return out[:used]
