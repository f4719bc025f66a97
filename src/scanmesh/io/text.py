"""Text clouds (XYZ/TXT/CSV/ASC): the layout of the file (header, delimiter, columns), then the
compiled parser (text_pieces.py over the kernels of text_parse.py), or numpy's loadtxt for
whatever it cannot read the same way."""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def _not_utf8(line, number):
    """Why a line is not read: bytes of another text encoding (Latin-1, Windows-1252), or binary."""
    if b"\0" not in line and sum(b < 9 or 13 < b < 32 for b in line) == 0:
        return f"line {number} is not UTF-8 text (Latin-1 or Windows-1252?): save the file as UTF-8"
    return f"not a text point cloud (binary data on line {number})"


def text_layout(path):
    """(rows to skip, delimiter, the x, y, z columns) from the first lines of a text cloud.

    A first line that is not numbers is a header; when it names columns x,
    y and z (any case, quoted or not) those columns are read, else the first
    three.  A UTF-8 byte-order mark is not part of the first value.
    """
    skip = 0
    with open(path, "rb") as fh:
        for raw in fh:
            bare = raw.lstrip(b"\xef\xbb\xbf" if skip == 0 else b"").strip()
            if not bare or bare.startswith(b"#") or bare.startswith(b"//"):  # a comment may hold any bytes
                skip += 1
                continue
            try:
                line = raw.decode("utf-8-sig" if skip == 0 else "utf-8").strip()
            except UnicodeDecodeError:
                raise InputError(f"{path}: {_not_utf8(bare, skip + 1)}") from None
            if not line or line.startswith("#") or line.startswith("//"):
                skip += 1
                continue
            delim = "," if "," in line else (";" if ";" in line else None)
            fields = [f.strip().strip("\"'").lower() for f in line.split(delim)]
            try:
                if len(fields) < 3:
                    raise ValueError
                [float(f) for f in fields[:3]]
            except ValueError:
                return skip + 1, delim, _named_columns(path, fields)  # a header line
            return skip, delim, (0, 1, 2)
    return skip, None, (0, 1, 2)


def _named_columns(path, names):
    """The indices of x, y and z in a header's names; the first three columns when it names none."""
    if not {"x", "y", "z"} & set(names):
        return (0, 1, 2)
    missing = [c for c in ("x", "y", "z") if c not in names]
    if missing:
        raise InputError(f"{path}: the header names columns but not {', '.join(missing)}")
    return tuple(names.index(c) for c in ("x", "y", "z"))


def read_text(path):
    skip, delim, cols = text_layout(path)
    from .text_pieces import parse

    fast = parse(path, skip, delim, cols)  # None: loadtxt reads it (and says what is wrong)
    if fast is not None and len(fast):
        return fast
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty body is reported below, not as a warning
            a = np.loadtxt(
                path,
                delimiter=delim,
                skiprows=skip,
                usecols=cols,
                comments=("#", "//"),
                ndmin=2,
                encoding="utf-8-sig",
            )
    except UnicodeDecodeError:  # a ValueError too: first
        a = _latin1_table(path, delim, skip, cols)  # a comment further down in another encoding
    except (ValueError, IndexError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else "unparsable"
        if _decimal_commas(path, skip, delim):
            msg = "its numbers have decimal commas (1,5): scanmesh reads decimal points (1.5)"
        raise InputError(f"{path}: not a numeric x y z table ({msg})") from None
    return np.ascontiguousarray(a, dtype=np.float64)


def _decimal_commas(path, skip, delim):
    """Whether the first rows' numbers are written with a decimal comma (1,5;2,25;3 or 1,5 2,25 3)."""
    import re

    with open(path, "rb") as fh:
        rows = [line for _, line in zip(range(skip + 5), fh, strict=False)][skip:]
    value = rb"[-+]?\d+(?:,\d+)?"  # a number with a decimal comma, or a whole one
    between = rb"\s*;\s*" if delim == ";" else rb"\s+" if delim in (None, ",") else rb"\s*\t\s*"
    pattern = re.compile(rb"\s*" + value + rb"(?:" + between + value + rb"){2,}\s*$")
    rows = [r for r in rows if r.strip()]
    return bool(rows) and all(pattern.match(r) for r in rows) and any(b"," in r for r in rows)


def _latin1_table(path, delim, skip, cols):
    """loadtxt once more, every byte a character: numbers are ASCII, comments may be anything."""
    try:
        return np.loadtxt(
            path, delimiter=delim, skiprows=skip, usecols=cols, comments=("#", "//"), ndmin=2, encoding="latin-1"
        )
    except (ValueError, IndexError):
        with open(path, "rb") as fh:
            lines = fh.read(1 << 16).splitlines()[skip : skip + 1] or [b""]
        raise InputError(f"{path}: {_not_utf8(lines[0], skip + 1)}") from None
