"""Atomic file writes: the one way this package replaces a file.

Each file is written to a temporary name beside it (unique to the writing process) and renamed
over it, so that a crash leaves the previous file or the new one, never a torn file, and two
processes writing the same file never share a temporary one.  A failed write removes its
temporary file.
"""
import os
from contextlib import contextmanager
from pathlib import Path

import numpy as np

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_savez", "atomic_savefig"]


@contextmanager
def atomic_path(path, suffix=""):
    """Yields a temporary path beside ``path`` (``<name>.<pid>.tmp<suffix>``) to be written; on
    leaving the block it is renamed over ``path`` (removed instead if the block raised)."""
    path = Path(path)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp{suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _write_synced(path, write, suffix=""):
    with atomic_path(path, suffix) as tmp:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())


def atomic_write_bytes(path, data: bytes):
    """Write data to path through a temporary file and a rename (never a half-written file)."""
    _write_synced(path, lambda f: f.write(data))


def atomic_savez(path, arrays: dict):
    """np.savez of ``arrays`` to path, atomically."""
    _write_synced(path, lambda f: np.savez(f, **arrays), ".npz")


def atomic_savefig(fig, path, **kwargs):
    """fig.savefig(path, **kwargs), atomically (the temporary name keeps the file type's suffix)."""
    path = Path(path)
    with atomic_path(path, path.suffix) as tmp:
        fig.savefig(tmp, **kwargs)
