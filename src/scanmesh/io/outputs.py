"""Outputs that never half-exist: every output checked before any work, written to a temporary
name and renamed, and the outputs of one command renamed together (``staged_outputs``)."""

from __future__ import annotations

import contextlib
import errno
import os
import re
import shutil
import socket
import stat
import tempfile

from ..errors import ScanmeshError


def check_outputs(outputs, inputs, folders=None):
    """Refuse, before any work, outputs that would lose data.

    ``outputs`` maps a name (for the message: "-o", "--json", ...) to a path.
    An output may not be an input or another output (compared after
    following symlinks, and as files: the same device and inode, so a hard
    link or a bind mount of the input is caught), nor anything but a regular
    file (a device, a FIFO, a socket: the temporary file would be renamed
    over it), nor read-only, nor a name the folder cannot hold. A symlinked
    output is followed: the file it points to is replaced and the link
    stays; a symlink loop is refused.  ``folders`` maps a name to a folder
    the command writes into (a --report folder): not an input or output
    path, a folder if it exists, else made in a writable parent.
    """
    real_inputs = {os.path.realpath(p): p for p in inputs if p is not None}
    input_files = {key: p for p in inputs if p is not None and (key := _identity(p)) is not None}
    output_files = {}
    seen = {}
    new_folders = _check_folders(folders or {}, set(real_inputs), outputs)
    folders_written = set()
    for name, path in outputs.items():
        if path is None:
            continue
        path = os.fspath(path)
        if path.endswith(os.sep) or (os.altsep and path.endswith(os.altsep)):
            raise ScanmeshError(f"cannot write {path}: the name ends in a separator, so it names a folder")
        st = _stat(path)  # follows links: /proc/self/fd/1 is the terminal or pipe it names
        if st is not None and not stat.S_ISREG(st.st_mode) and not stat.S_ISDIR(st.st_mode):
            raise ScanmeshError(f"cannot write {path}: it is not a regular file (a device, FIFO or socket)")
        real = os.path.realpath(path)
        key = (st.st_dev, st.st_ino) if st is not None else None
        if real in real_inputs or key in input_files:
            was = real_inputs.get(real) or input_files[key]
            raise ScanmeshError(f"{name} {path}: the output would overwrite the input {was} (the same file)")
        if real in seen or key in output_files:
            other = seen.get(real) or output_files[key]
            raise ScanmeshError(f"{name} {path}: the same file as {other}; outputs must be different files")
        seen[real] = f"{name} {path}"
        if key is not None:
            output_files[key] = f"{name} {path}"
        folder = os.path.dirname(real)
        if folder in new_folders and not os.path.exists(folder):
            folder = os.path.dirname(folder)
        if not os.path.isdir(folder):
            raise ScanmeshError(f"cannot write {path}: {_not_a_folder(folder)}")
        if not os.access(folder, os.W_OK):
            raise ScanmeshError(f"cannot write {path}: folder {folder} is not writable")
        _check_name(path, real, folder)
        folders_written.add(folder)
        if st is not None:
            if stat.S_ISDIR(st.st_mode):
                raise ScanmeshError(f"cannot write {path}: it is a folder")
            if not st.st_mode & 0o222:
                raise ScanmeshError(f"cannot write {path}: it is read-only")
    for folder in sorted(folders_written):  # each folder once, however many outputs go there
        remove_stale(folder)


def _check_folders(folders, real_inputs, outputs):
    """The folders a command writes into: not an input or output path, a folder if it exists, else
    made in a writable parent. Returns the ones to be made."""
    new_folders = set()
    for name, folder in folders.items():
        real = os.path.realpath(folder)
        others = real_inputs | {os.path.realpath(p) for p in outputs.values() if p is not None}
        if real in others:
            raise ScanmeshError(f"{name} {folder}: the same path as another input or output")
        if os.path.exists(real) and not os.path.isdir(real):
            raise ScanmeshError(f"{name} {folder}: exists and is not a folder")
        if not os.path.exists(real):
            parent = os.path.dirname(real)
            if not os.path.isdir(parent) or not os.access(parent, os.W_OK):
                raise ScanmeshError(f"{name} {folder}: cannot create it there ({parent} is not a writable folder)")
            new_folders.add(real)
    return new_folders


def _stat(path):
    """os.stat of ``path`` (links followed), None when it does not exist; a link loop or a name too
    long is refused."""
    try:
        return os.stat(path)
    except OSError as exc:
        if exc.errno in (errno.ENOENT, errno.ENOTDIR):
            return None
        if exc.errno == errno.ELOOP:
            raise ScanmeshError(f"cannot write {path}: it is a symlink loop") from None
        raise ScanmeshError(f"cannot write {path}: {exc.strerror}") from None


def _identity(path):
    """(device, inode) of an existing file, else None."""
    try:
        st = os.stat(path)
    except (OSError, ValueError, TypeError):
        return None
    return (st.st_dev, st.st_ino)


def _check_name(path, real, folder):
    """Refuse a name the folder's file system cannot hold (checked before any work, not at the rename)."""
    try:
        name_max = os.pathconf(folder, "PC_NAME_MAX")
        path_max = os.pathconf(folder, "PC_PATH_MAX")
    except (OSError, ValueError):
        return
    if len(os.fsencode(os.path.basename(real))) > name_max:
        raise ScanmeshError(f"cannot write {path}: the name is longer than its file system allows ({name_max} bytes)")
    if len(os.fsencode(real)) >= path_max:
        raise ScanmeshError(f"cannot write {path}: the path is longer than its file system allows ({path_max} bytes)")


_staged = None  # while staged_outputs() runs: [(temporary, destination), ...]


@contextlib.contextmanager
def staged_outputs():
    """Every output written inside goes to a temporary file; all are renamed at the end, or none.

    On any error (a full disk while the JSON is written, Ctrl-C, SIGTERM, a
    rename that fails) the temporary files go and every old output stays as
    it was: each output replaced before the failure is put back from a hard
    link kept of its old file.
    """
    global _staged
    outer, _staged = _staged, []
    done = []  # (destination, hard link of its old file or None) of the renames made
    try:
        yield
        for tmp, path in _staged:
            backup = _keep(path)
            done.append((path, backup))
            try:
                os.replace(tmp, path)
            except OSError as exc:
                raise ScanmeshError(f"cannot write {path}: {exc.strerror}") from None
    except BaseException:
        for path, backup in reversed(done):
            with contextlib.suppress(OSError):
                if backup is not None and _identity(backup) != _identity(path):
                    os.replace(backup, path)
                if backup is not None and os.path.exists(backup):  # not replaced: path is still that file
                    os.unlink(backup)
        for tmp, _ in _staged:
            if os.path.exists(tmp):
                os.unlink(tmp)
        raise
    else:
        for _, backup in done:
            if backup is not None:
                with contextlib.suppress(OSError):
                    os.unlink(backup)
    finally:
        _staged = outer


def _keep(path):
    """A hard link to ``path``'s old file (to put it back if a later rename fails), or None."""
    if not os.path.exists(path):
        return None
    backup = os.path.join(os.path.dirname(path), f"{temporary_prefix()}{os.urandom(4).hex()}.bak")
    try:
        os.link(path, backup)
    except OSError:  # a file system without hard links: that output cannot be put back
        return None
    return backup


def temporary_prefix(kind=".scanmesh-"):
    """Our temporary names carry the host and process, so a later run can tell a dead run's."""
    return f"{kind}{socket.gethostname()}-{os.getpid()}-"


_OURS = re.compile(
    r"^(?:\.scanmesh-(?P<host>.+)-(?P<pid>\d+)-[^-]*\.(?:tmp|bak)|scanmesh-tiles-(?P<thost>.+)-(?P<tpid>\d+)-[^-]*)$"
)


def remove_stale(folder):
    """Remove the temporary files (and tile folders) a killed run of ours on this host left in
    ``folder``; returns their names."""
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    host = socket.gethostname()
    for name in names:
        m = _OURS.match(name)
        if m is None or (m["host"] or m["thost"]) != host or _alive(int(m["pid"] or m["tpid"])):
            continue
        path = os.path.join(folder, name)
        with contextlib.suppress(OSError):
            if os.path.isdir(path) and not os.path.islink(path):
                shutil.rmtree(path)
            else:
                os.unlink(path)
            removed.append(name)
    return removed


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process: alive
        return True
    return True


def pending(path):
    """Where ``path``'s new content is now: its temporary file while staged, else the path itself."""
    real = os.path.realpath(path)
    for tmp, dest in _staged or ():
        if dest == real:
            return tmp
    return path


def _permissions(tmp, path):
    """The new file gets the old one's mode and owner (where we may), else the usual permissions
    (mkstemp makes 0600)."""
    try:
        st = os.stat(path)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        return
    os.chmod(tmp, stat.S_IMODE(st.st_mode))
    if (st.st_uid, st.st_gid) != (os.getuid(), os.getgid()):
        with contextlib.suppress(OSError):
            os.chown(tmp, st.st_uid, st.st_gid)


def atomic_write(path, write):
    """Write through ``write(fh)`` to a temporary file beside ``path``, then rename it over ``path``.

    The destination is ``path`` with symlinks followed; inside
    staged_outputs() the rename waits for the others.
    """
    path = os.path.realpath(os.fspath(path))
    folder = os.path.dirname(path)
    if not os.path.isdir(folder):
        raise ScanmeshError(f"cannot write {path}: {_not_a_folder(folder)}")
    if os.path.exists(path) and not os.path.isfile(path):
        raise ScanmeshError(f"cannot write {path}: it is not a regular file")
    try:
        fd, tmp = tempfile.mkstemp(prefix=temporary_prefix(), suffix=".tmp", dir=folder)
    except OSError as exc:
        raise ScanmeshError(f"cannot write {path}: {exc.strerror}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        _permissions(tmp, path)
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


def _not_a_folder(folder):
    """Why ``folder`` cannot hold a file: it is a file, or it is not there."""
    while folder and not os.path.exists(folder):
        parent = os.path.dirname(folder)
        if parent == folder:
            break
        folder = parent
    if os.path.exists(folder) and not os.path.isdir(folder):
        return f"{folder} is a file, not a folder"
    return f"folder {folder} does not exist"
