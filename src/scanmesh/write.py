"""Stage: write. STL output, binary by default, ASCII on request (paper 3.9).

Facets are oriented so their unit normal points up (+Z), and that normal is
written (pycam trusts stored normals; OpenCAMLib recomputes them).  A binary
header never starts with ``solid`` (OpenCAMLib would then parse the file as
ASCII).  Files are written to a temporary name and renamed, so a failure
never leaves a half-written STL behind.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile

import numpy as np

from .errors import ScanmeshError

STL_RECORD = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def facet_normals(v):
    """Unit normals of (T, 3, 3) float32 facets, computed in float64."""
    v = v.astype(np.float64)
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    length = np.linalg.norm(n, axis=1)
    length[length == 0] = 1.0
    return n / length[:, None]


def stl_facets(vertices, triangles):
    """(T, 3, 3) float32 facet corners, each facet turned so its normal points up."""
    f = vertices[triangles].astype(np.float32)
    v = f.astype(np.float64)
    nz = (v[:, 1, 0] - v[:, 0, 0]) * (v[:, 2, 1] - v[:, 0, 1]) - (v[:, 1, 1] - v[:, 0, 1]) * (v[:, 2, 0] - v[:, 0, 0])
    down = nz < 0
    f[down] = f[down][:, ::-1]
    return f


SHORT_UNITS = {"metre": "m", "foot": "ft", "US survey foot": "US ft"}


def unit_label(units: str | None) -> str:
    """The short name of the cloud's unit for headers, tables and axes: mm unless the file said otherwise (SPEC)."""
    return SHORT_UNITS.get(units, units) or "mm"


def header_text(note, units=None):
    """The 80-byte binary STL header: the cloud's unit, then the note."""
    unit = unit_label(units)
    text = (f"scanmesh STL, units {unit}. " + note).encode("ascii", "replace")[:80]
    return text.ljust(80, b" ")


def check_outputs(outputs, inputs, folders=None):
    """Refuse, before any work, outputs that would lose data.

    ``outputs`` maps a name (for the message: "-o", "--json", ...) to a path.
    An output may not be an input or another output (compared after
    following symlinks), nor anything but a regular file (a device, a FIFO,
    a socket: the temporary file would be renamed over it), nor read-only.
    A symlinked output is followed: the file it points to is replaced and the
    link stays.  ``folders`` maps a name to a folder the command writes into
    (a --report folder): not an input or output path, a folder if it exists,
    else made in a writable parent.
    """
    real_inputs = {os.path.realpath(p): p for p in inputs if p is not None}
    seen = {}
    new_folders = set()
    for name, folder in (folders or {}).items():
        real = os.path.realpath(folder)
        others = set(real_inputs) | {os.path.realpath(p) for p in outputs.values() if p is not None}
        if real in others:
            raise ScanmeshError(f"{name} {folder}: the same path as another input or output")
        if os.path.exists(real) and not os.path.isdir(real):
            raise ScanmeshError(f"{name} {folder}: exists and is not a folder")
        if not os.path.exists(real):
            parent = os.path.dirname(real)
            if not os.path.isdir(parent) or not os.access(parent, os.W_OK):
                raise ScanmeshError(f"{name} {folder}: cannot create it there ({parent} is not a writable folder)")
            new_folders.add(real)
    for name, path in outputs.items():
        if path is None:
            continue
        path = os.fspath(path)
        try:
            st = os.stat(path)  # follows links: /proc/self/fd/1 is the terminal or pipe it names
        except OSError:
            st = None
        if st is not None and not stat.S_ISREG(st.st_mode) and not stat.S_ISDIR(st.st_mode):
            raise ScanmeshError(f"cannot write {path}: it is not a regular file (a device, FIFO or socket)")
        real = os.path.realpath(path)
        if real in real_inputs:
            raise ScanmeshError(f"{name} {path}: the output would overwrite the input {real_inputs[real]}")
        if real in seen:
            raise ScanmeshError(f"{name} {path}: the same file as {seen[real]}; outputs must be different files")
        seen[real] = f"{name} {path}"
        folder = os.path.dirname(real)
        if folder in new_folders and not os.path.exists(folder):
            folder = os.path.dirname(folder)
        if not os.path.isdir(folder):
            raise ScanmeshError(f"cannot write {path}: folder {folder} does not exist")
        if not os.access(folder, os.W_OK):
            raise ScanmeshError(f"cannot write {path}: folder {folder} is not writable")
        if st is not None:
            if stat.S_ISDIR(st.st_mode):
                raise ScanmeshError(f"cannot write {path}: it is a folder")
            if not st.st_mode & 0o222:
                raise ScanmeshError(f"cannot write {path}: it is read-only")


_staged = None  # while staged_outputs() runs: [(temporary, destination), ...]


@contextlib.contextmanager
def staged_outputs():
    """Every output written inside goes to a temporary file; all are renamed at the end, or none.

    On any error (a full disk while the JSON is written, Ctrl-C, SIGTERM)
    the temporary files go and every old output stays as it was.
    """
    global _staged
    outer, _staged = _staged, []
    try:
        yield
        for tmp, path in _staged:
            os.replace(tmp, path)
    except BaseException:
        for tmp, _ in _staged:
            if os.path.exists(tmp):
                os.unlink(tmp)
        raise
    finally:
        _staged = outer


def pending(path):
    """Where ``path``'s new content is now: its temporary file while staged, else the path itself."""
    real = os.path.realpath(path)
    for tmp, dest in _staged or ():
        if dest == real:
            return tmp
    return path


def _atomic_write(path, write):
    """Write through ``write(fh)`` to a temporary file beside ``path``, then rename it over ``path``.

    The destination is ``path`` with symlinks followed; inside
    staged_outputs() the rename waits for the others.
    """
    path = os.path.realpath(os.fspath(path))
    folder = os.path.dirname(path)
    if not os.path.isdir(folder):
        raise ScanmeshError(f"cannot write {path}: folder {folder} does not exist")
    if os.path.exists(path) and not os.path.isfile(path):
        raise ScanmeshError(f"cannot write {path}: it is not a regular file")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".scanmesh-", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise ScanmeshError(f"cannot write {path}: {exc.strerror}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual permissions
        if _staged is not None:
            _staged.append((tmp, path))
        else:
            os.replace(tmp, path)
    except OSError as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise ScanmeshError(f"cannot write {path}: {exc.strerror}") from None
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_stl(
    path: str | os.PathLike,
    vertices: np.ndarray,
    triangles: np.ndarray,
    ascii: bool = False,
    note: str = "",
    units: str | None = None,
) -> None:
    """Write facets (vertices (V, 3), triangles (T, 3)) as an STL file."""
    facets = stl_facets(np.asarray(vertices), np.asarray(triangles))
    normals = facet_normals(facets).astype(np.float32)

    def binary(fh):
        rec = np.zeros(len(facets), STL_RECORD)
        rec["normal"] = normals
        rec["v"] = facets
        fh.write(header_text(note, units))
        fh.write(np.uint32(len(facets)).tobytes())
        fh.write(rec.tobytes())

    def text(fh):
        # the name line carries what the binary header does (unit, origin), so check reads it back alike
        fh.write(b"solid " + header_text(note, units).rstrip() + b"\n")
        lines = []
        for n, f in zip(normals, facets, strict=False):
            lines.append(
                "facet normal %.7e %.7e %.7e\n  outer loop\n" % tuple(n)
                + "".join("    vertex %.9g %.9g %.9g\n" % tuple(p) for p in f)
                + "  endloop\nendfacet\n"
            )
        fh.write("".join(lines).encode("ascii"))
        fh.write(b"endsolid scanmesh\n")

    _atomic_write(path, text if ascii else binary)
