"""Step 2 of a tiled run: each point written to the file of every piece it lies in (its tile, and
the seam strips and corners whose rectangles hold it), past the page cache."""

from __future__ import annotations

import errno
import os
from typing import NamedTuple

import cython
import numpy as np
from cython.parallel import prange

from ..core.tolerances import FILL_CHUNKS, PIECE_BLOCK, PIECE_STAGE, SEAM_STRIP_CELLS
from ..stages.cells import sort_plan
from .stream import chunks, finite_rows

if cython.compiled:
    from cython.cimports.scanmesh.stages.grid import slab
else:
    from ..stages.grid import slab


class Part(NamedTuple):
    """A piece of the work: its points' file, its start-grid columns and rows (lo, hi), its seam lines
    (centred x0, x1, y0, y1; NaN: none)."""

    name: str
    cols: tuple
    rows: tuple
    lines: tuple


NAN = float("nan")


def parts(sv, cols, rows, folder):
    """The pieces of step 3 and 4: corners (k, j): the 2 x 2 rectangles around the crossing of inner
    tile lines cols[k] and rows[j]; vertical seam segments (k, b): SEAM_STRIP_CELLS columns either
    side of cols[k] along tile row b; horizontal ones (j, a); and the tiles (a, b)."""
    nx, ny = len(cols) - 1, len(rows) - 1
    nsx, nsy = len(sv.gx) - 1, len(sv.gy) - 1
    w = SEAM_STRIP_CELLS
    f = os.path.join
    corners = {
        (k, j): Part(
            f(folder, f"corner_{k}_{j}.bin"),
            (cols[k] - 1, cols[k] + 1),
            (rows[j] - 1, rows[j] + 1),
            (sv.gx[cols[k]], NAN, sv.gy[rows[j]], NAN),
        )
        for k in range(1, nx)
        for j in range(1, ny)
    }
    vertical = {
        (k, b): Part(
            f(folder, f"vseam_{k}_{b}.bin"),
            (max(0, cols[k] - w), min(nsx, cols[k] + w)),
            (rows[b], rows[b + 1]),
            (sv.gx[cols[k]], NAN, NAN, NAN),
        )
        for k in range(1, nx)
        for b in range(ny)
    }
    horizontal = {
        (j, a): Part(
            f(folder, f"hseam_{j}_{a}.bin"),
            (cols[a], cols[a + 1]),
            (max(0, rows[j] - w), min(nsy, rows[j] + w)),
            (NAN, NAN, sv.gy[rows[j]], NAN),
        )
        for j in range(1, ny)
        for a in range(nx)
    }
    tiles = {}
    for b in range(ny):
        for a in range(nx):
            x0, x1, y0, y1 = sv.gx[cols[a]], sv.gx[cols[a + 1]], sv.gy[rows[b]], sv.gy[rows[b + 1]]
            lines = (x0 if a > 0 else NAN, x1 if a < nx - 1 else NAN, y0 if b > 0 else NAN, y1 if b < ny - 1 else NAN)
            tiles[(a, b)] = Part(f(folder, f"tile_{a}_{b}.bin"), (cols[a], cols[a + 1]), (rows[b], rows[b + 1]), lines)
    return corners, vertical, horizontal, tiles


def _near(lines, width, n):
    """For each of n grid columns (or rows): the index k of the line lines[k] it lies within ``width``
    of (columns lines[k] - width .. lines[k] + width - 1), or -1."""
    out = np.full(n, -1, np.int64)
    for k, c in enumerate(lines):
        out[max(0, c - width) : min(n, c + width)] = k
    return out


@cython.ccall
def _piece_keys(
    x: cython.const[cython.double][:],
    y: cython.const[cython.double][:],
    cx: cython.double,
    cy: cython.double,
    gx: cython.const[cython.double][::1],
    gy: cython.const[cython.double][::1],
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    tcol: cython.const[cython.longlong][::1],
    trow: cython.const[cython.longlong][::1],
    vk: cython.const[cython.longlong][::1],
    hk: cython.const[cython.longlong][::1],
    ck: cython.const[cython.longlong][::1],
    cr: cython.const[cython.longlong][::1],
    keys: cython.longlong[:, :],
) -> cython.void:
    """Each point's pieces, from its start-grid rectangle (i, j), of nx x ny tiles: keys[0] its tile,
    keys[1] its vertical seam strip, keys[2] its horizontal one, keys[3] its corner patch (-1: none)."""
    p: cython.Py_ssize_t
    for p in prange(x.shape[0], nogil=True, schedule="static"):
        i = slab(x[p] - cx, gx)
        j = slab(y[p] - cy, gy)
        keys[0, p] = trow[j] * nx + tcol[i]
        keys[1, p] = vk[i] * ny + trow[j] if vk[i] >= 0 else -1
        keys[2, p] = hk[j] * nx + tcol[i] if hk[j] >= 0 else -1
        keys[3, p] = ck[i] * (ny - 1) + cr[j] if ck[i] >= 0 and cr[j] >= 0 else -1


def _group_rows(key, nkeys, c, out):
    """The rows of c whose key is >= 0 into out, grouped by key, in input order within a group
    (cells.sort_plan in FILL_CHUNKS slices, filled on the cores); returns the groups' starts (nkeys + 1)."""
    start, at = sort_plan(key, nkeys, FILL_CHUNKS)
    _fill_groups(key, c, at, out)
    return start


@cython.ccall
def _fill_groups(
    key: cython.const[cython.longlong][::1],
    c: cython.const[cython.double][:, :],
    at: cython.longlong[:, ::1],
    out: cython.double[:, ::1],
) -> cython.void:
    n: cython.Py_ssize_t = key.shape[0]
    chunks_: cython.Py_ssize_t = at.shape[0]
    step: cython.Py_ssize_t = (n + chunks_ - 1) // chunks_
    s: cython.Py_ssize_t
    p: cython.Py_ssize_t
    for s in prange(chunks_, nogil=True, schedule="static"):
        for p in range(s * step, min(n, (s + 1) * step)):
            k = key[p]
            if k >= 0:
                i = at[s, k]
                at[s, k] = i + 1
                out[i, 0], out[i, 1], out[i, 2] = c[p, 0], c[p, 1], c[p, 2]


class _Stage:
    """One buffer aligned for direct writes, shared by the piece files of a bucket pass."""

    def __init__(self, size=PIECE_STAGE):
        raw = np.empty(size + PIECE_BLOCK, np.uint8)
        at = -raw.ctypes.data % PIECE_BLOCK
        self.buf = raw[at : at + size]


class _PieceFile:
    """A piece's temporary file, appended to: past the page cache in whole blocks where the system
    allows it (O_DIRECT), the last short block padded and the file cut back to its length on close;
    a plain buffered file elsewhere, or from the first direct write the file system refuses."""

    def __init__(self, name, stage):
        self.name, self.stage, self.size = name, stage, 0
        self.carry = b""  # the bytes past the last whole block written
        self.fd, self.fh = -1, None
        try:
            self.fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_DIRECT, 0o600)
        except (AttributeError, OSError):  # no O_DIRECT here (macOS, Windows) or not on this file system
            self.fh = open(name, "wb")  # noqa: SIM115 (closed by close())

    def write(self, data):
        data = memoryview(data).cast("B")
        self.size += len(data)
        buf, at = self.stage.buf, 0
        while self.fh is None and at < len(data):
            n = len(self.carry)
            take = min(len(data) - at, len(buf) - n)
            whole = (n + take) // PIECE_BLOCK * PIECE_BLOCK
            if whole == 0:  # less than a block in all: kept for the next write
                self.carry += bytes(data[at : at + take])
                return
            buf[:n] = np.frombuffer(self.carry, np.uint8)
            buf[n:whole] = np.frombuffer(data[at : at + whole - n], np.uint8)
            self.carry = b""
            at += whole - n
            self._direct(buf[:whole])
        if self.fh is not None:
            self.fh.write(data[at:])

    def _direct(self, block):
        try:
            if os.write(self.fd, block) != len(block):
                raise OSError(errno.EIO, f"{self.name}: a short write")
            return
        except OSError as exc:
            if exc.errno != errno.EINVAL:  # a full disk and the like are errors; EINVAL: no direct I/O
                raise
        os.close(self.fd)  # on as a buffered file after the whole blocks written
        self.fd = -1
        self.fh = open(self.name, "r+b")  # noqa: SIM115 (closed by close())
        self.fh.seek(0, os.SEEK_END)
        self.fh.write(block)

    def close(self):
        if self.fh is None and self.carry:
            pad = self.stage.buf[:PIECE_BLOCK]
            pad[: len(self.carry)] = np.frombuffer(self.carry, np.uint8)
            pad[len(self.carry) :] = 0
            self.carry = b""
            self._direct(pad)
        if self.fh is None:
            os.ftruncate(self.fd, self.size)
            os.close(self.fd)
        else:
            self.fh.write(self.carry)
            self.fh.truncate(self.size)
            self.fh.close()


def _write_groups(files, names, key, c, out, stage):
    """Append each group of rows of c (key >= 0 names the group's file in ``names``) to its file;
    ``out``: room for the rows, grouped there first."""
    start = _group_rows(key, len(names), c, out)
    for k in np.flatnonzero(np.diff(start)):
        name = names[k]
        if name not in files:
            files[name] = _PieceFile(name, stage)
        files[name].write(out[start[k] : start[k + 1]])


def bucket(path, tiling, folder):
    """Step 2: every finite point appended (raw float64 x, y, z) to the file of each piece it lies in
    (its tile, and the seam segments and corners whose rectangles hold it)."""
    sv, cols, rows = tiling.survey, tiling.cols, tiling.rows
    nx, ny = len(cols) - 1, len(rows) - 1
    nsx, nsy = len(sv.gx) - 1, len(sv.gy) - 1
    corners, vertical, horizontal, tiles = pieces = parts(sv, cols, rows, folder)
    tcol, trow = np.repeat(np.arange(nx), np.diff(cols)), np.repeat(np.arange(ny), np.diff(rows))
    # which inner line (1 .. n-1) a column or row is near, for the strips and the corners
    inner_cols, inner_rows = cols[1 : len(cols) - 1], rows[1 : len(rows) - 1]
    vk, hk = _near(inner_cols, SEAM_STRIP_CELLS, nsx), _near(inner_rows, SEAM_STRIP_CELLS, nsy)
    ck, cr = _near(inner_cols, 1, nsx), _near(inner_rows, 1, nsy)
    names = [
        [tiles[(a, b)].name for b in range(ny) for a in range(nx)],
        [vertical[(k, b)].name for k in range(1, nx) for b in range(ny)],
        [horizontal[(j, a)].name for j in range(1, ny) for a in range(nx)],
        [corners[(k, j)].name for k in range(1, nx) for j in range(1, ny)],
    ]
    files, stage = {}, _Stage()
    centre = sv.frame.centre
    keys = out = np.empty((0, 3))
    try:
        for c in chunks(path):
            c, _ = finite_rows(c)
            if not len(c):
                continue
            if len(out) < len(c):  # room for a chunk's keys and grouped rows, made once
                keys, out = np.empty((4, len(c)), np.int64), np.empty((len(c), 3))
            key4 = keys[:, : len(c)]
            _piece_keys(c[:, 0], c[:, 1], centre[0], centre[1], sv.gx, sv.gy, nx, ny, tcol, trow, vk, hk, ck, cr, key4)
            for key, group in zip(key4, names, strict=True):
                _write_groups(files, group, key, c, out, stage)
    finally:
        for fh in files.values():
            fh.close()
    return pieces


def load_piece(name):
    if not os.path.exists(name):
        return np.empty((0, 3))
    return np.fromfile(name, dtype=np.float64).reshape(-1, 3)
