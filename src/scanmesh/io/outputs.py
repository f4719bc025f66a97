"""Outputs that never half-exist: every output checked before any work, written to a temporary
name and renamed, and the outputs of one command renamed together (``staged_outputs``)."""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile

from ..errors import ScanmeshError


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


def atomic_write(path, write):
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
