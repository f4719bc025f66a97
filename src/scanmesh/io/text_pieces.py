"""The text parser's driver: map or read the file, cut it at line ends into pieces, have
``text_parse``'s kernels parse them in parallel, read the few tokens they leave to ``float``,
and pack the pieces' rows in the file's order."""

import mmap

import numpy as np

from ..core.tolerances import TEXT_CHUNK_BYTES, TEXT_CHUNKS, TEXT_SLOW_TOKENS
from .text_parse import FAST_DELIM_REFUSED, OK, P10, _count_lines, _pack, _parse_all

_SLOW_CHARS = frozenset("0123456789+-.eEnNaAiIfFtTyY")  # of a token float() may read as a number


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
    cuts, last = [start], start
    for c in range(1, k):
        i = mm.find(b"\n", max(last, start + (n - start) * c // k), n)
        last = n if i < 0 else i + 1
        cuts.append(last)
    cuts.append(n)
    cuts = np.array(cuts, np.int64)
    counts = np.empty(k, np.int64)
    _count_lines(buf, cuts, counts)
    first = np.concatenate([[0], np.cumsum(counts)[: k - 1]]).astype(np.int64)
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
