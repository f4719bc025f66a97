"""NPY clouds: a float64 (N, 3) file is mapped, not copied."""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def read_npy(path):
    """An .npy file's points. A float64 (N, 3) C-ordered file is mapped, not copied: its pages come
    from the file as the stages first read them; the cloud is only read."""
    try:
        a = np.load(path, mmap_mode="r", allow_pickle=False)
    except Exception as exc:  # numpy raises ValueError/EOFError/OSError for damaged files
        raise InputError(f"{path}: unreadable NPY file ({exc})") from None
    if a.dtype.names:
        try:
            a = np.column_stack([a[n] for n in ("x", "y", "z")])
        except (KeyError, ValueError):
            raise InputError(f"{path}: NPY record array needs fields x, y, z") from None
    if np.iscomplexobj(a):
        raise InputError(f"{path}: NPY array holds complex numbers; a cloud is real x, y, z")
    if a.ndim == 2 and a.shape[0] == 3 and a.shape[1] > 3:
        raise InputError(f"{path}: NPY array is (3, {a.shape[1]}): points must be rows; save its transpose")
    if a.ndim != 2 or a.shape[1] < 3 or not np.issubdtype(a.dtype, np.number):
        raise InputError(f"{path}: NPY array must be numeric (N, 3), got {a.dtype} {a.shape}")
    return np.ascontiguousarray(a[:, :3], dtype=np.float64)
