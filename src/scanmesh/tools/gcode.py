"""G-code of a toolpath: rapids at the safe Z, plunges at the plunge feed, cuts at the feed, one
comment line naming the tool and every parameter; ``DIALECTS`` holds what LinuxCNC, Grbl and
Fanuc want differently. ``parse_gcode`` reads a program back (the tests check every cutting move)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Dialect:
    start: tuple  # lines after the comment
    end: tuple
    percent: bool = False  # % on the first and last line (Fanuc)
    program: str | None = None  # program number line (Fanuc)
    comment: str = "({})"


DIALECTS = {
    "linuxcnc": Dialect(start=("G21 G90 G17 G94", "G64 P0.005"), end=("M5", "M2")),
    "grbl": Dialect(start=("G21 G90 G17 G94",), end=("M5", "M2")),
    "fanuc": Dialect(
        start=("G21 G90 G17 G40 G49 G80 G94", "T1 M06", "G43 H1"),
        end=("M05", "G91 G28 Z0", "M30"),
        percent=True,
        program="O0001",
    ),
}


@dataclass
class Program:
    """G-code text and the figures of the path it drives."""

    text: str
    cutter_locations: int
    cut_length: float
    plunge_length: float
    rapid_length: float
    minutes: float
    moves: list = field(default_factory=list)  # (kind, x, y, z) per move: "rapid", "plunge" or "cut"


def gcode(passes, opts, safe_z, header):
    """The program: for each pass, retract to safe Z, rapid over its start, plunge, cut along it."""
    d = DIALECTS[opts.dialect]
    lines = ["%"] if d.percent else []
    if d.program:
        lines.append(d.program)
    lines.append(d.comment.format(comment_safe(header, opts.dialect)))
    lines += list(d.start)
    if opts.spindle:
        lines.append(f"S{opts.spindle:.0f} M3")
    moves = []
    pos = [None, None, None]

    def emit(kind, x, y, z, feed=None):
        words = []
        for axis, v, k in (("X", x, 0), ("Y", y, 1), ("Z", z, 2)):
            if v is not None and (pos[k] is None or abs(v - pos[k]) > 5e-5):
                words.append(f"{axis}{v:.4f}")
                pos[k] = round(v, 4)
        if words:
            code = "G0" if kind == "rapid" else "G1"
            lines.append(" ".join([code, *words] + ([f"F{feed:.0f}"] if feed else [])))
            moves.append((kind, pos[0], pos[1], pos[2]))

    emit("rapid", None, None, safe_z)
    n_cl = 0
    for p in passes:
        if len(p) < 2:
            continue
        n_cl += len(p)
        emit("rapid", None, None, safe_z)
        emit("rapid", p[0, 0], p[0, 1], None)
        emit("plunge", None, None, p[0, 2], opts.plunge_feed)
        first = True
        for x, y, z in p[1:].tolist():
            emit("cut", x, y, z, opts.feed if first else None)
            first = False
    emit("rapid", None, None, safe_z)
    lines += list(d.end)
    if d.percent:
        lines.append("%")
    figures = lengths(moves)
    minutes = figures[0] / opts.feed + figures[1] / opts.plunge_feed + figures[2] / opts.rapid
    return Program("\n".join(lines) + "\n", n_cl, *figures, minutes, moves)


def comment_safe(text, dialect):
    """A comment body no controller chokes on: no parentheses or semicolons, ASCII, upper case for Fanuc."""
    t = text.replace("(", "[").replace(")", "]").replace(";", ",").encode("ascii", "replace").decode()
    return t.upper() if dialect == "fanuc" else t


def lengths(moves):
    """Cut, plunge and rapid path lengths of the moves, each counted by the kind of move that ends it.

    Coordinates are the machine's after each move (None until an axis is first
    set: no length along it then)."""
    kinds = np.array([m[0] for m in moves])
    xyz = np.array([m[1:] for m in moves], dtype=np.float64)  # None -> NaN
    step = np.zeros(len(moves))
    step[1:] = np.linalg.norm(np.nan_to_num(np.diff(xyz, axis=0)), axis=1)
    return tuple(float(step[kinds == k].sum()) for k in ("cut", "plunge", "rapid"))


def parse_gcode(text):
    """Moves (kind "G0" or "G1", x, y, z) of a program this module wrote: modal coordinates filled in."""
    pos = [math.nan, math.nan, math.nan]
    code = None
    out = []
    for raw in text.splitlines():
        line = raw.split("(")[0].split(";")[0].strip().upper()
        if not line or line == "%":
            continue
        words = line.split()
        coords = {w[0]: float(w[1:]) for w in words if w[0] in "XYZ"}
        g = [w for w in words if w in ("G0", "G1", "G00", "G01")]
        if g:
            code = "G0" if g[0] in ("G0", "G00") else "G1"
        if coords and code:
            for k, axis in enumerate("XYZ"):
                if axis in coords:
                    pos[k] = coords[axis]
            out.append((code, *pos))
    return out
