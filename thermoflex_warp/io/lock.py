"""The output folder of a run: checked before the first step, and held by one run at a time.

- :func:`check_output_dir`: create the folder, write a probe file, rename it, remove it; any
  failure (an existing file, a folder under a file, a read-only folder, a name the file system
  refuses) is a :class:`CaseError` naming the option and the folder, before anything is computed.
- :func:`output_lock`: an exclusive ``fcntl.flock`` on ``DIR/.thermoflex.lock`` (which holds the
  holder's pid) for the whole run; a second run into the folder is refused with a CaseError
  naming the folder and that pid.  The lock goes with the process (kill -9 included: the kernel
  drops it), so a stale lock file never blocks.  Re-entrant within one process (the command line
  takes it, then ``Simulation.run`` asks again for the same folder).
"""
import errno
import fcntl
import os
from contextlib import contextmanager
from pathlib import Path

from ..errors import CaseError

LOCK_FILE = ".thermoflex.lock"
_held = {}          # real path of a locked folder -> [file descriptor, depth] (this process)


def check_output_dir(directory, key="--output") -> Path:
    """Create ``directory`` and prove that files can be written and renamed in it; CaseError(key) if not."""
    d = Path(directory)
    probe = d / f".thermoflex-probe.{os.getpid()}"
    tmp = probe.with_name(probe.name + ".tmp")
    try:
        if d.exists() and not d.is_dir():
            raise CaseError(key, str(d), "an existing file, not a folder", "a folder to write the run's files into")
        d.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as f:
            f.write(b"probe")
        os.replace(tmp, probe)
        probe.unlink()
    except OSError as exc:
        _remove(tmp)
        why = exc.strerror or str(exc)
        if exc.errno == errno.ENOTDIR:
            why = "a part of the path is a file, not a folder"
        elif exc.errno == errno.ENAMETOOLONG:
            why = "the name is too long for the file system"
        raise CaseError(key, str(d), f"the folder cannot be written ({why})",
                        "a folder where this user can create and rename files") from None
    return d


def _remove(p):
    try:
        p.unlink(missing_ok=True)
    except OSError:
        pass


def holder(directory):
    """The pid written in ``directory``'s lock file (None where there is none)."""
    try:
        return int((Path(directory) / LOCK_FILE).read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


@contextmanager
def output_lock(directory, key="--output"):
    """Hold the exclusive lock of ``directory`` (created, and checked writable) for the block."""
    d = check_output_dir(directory, key)
    real = os.path.realpath(d)
    if real in _held:
        _held[real][1] += 1
        try:
            yield d
        finally:
            _held[real][1] -= 1
        return
    try:
        fd = os.open(d / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:           # e.g. a lock file of another user that this one cannot open
        raise CaseError(key, str(d), f"its lock file {LOCK_FILE} cannot be opened ({exc.strerror})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            raise CaseError(key, str(d), f"the folder cannot be locked ({exc.strerror})") from None
        pid = holder(d)
        raise CaseError(key, str(d), f"in use by another thermoflex run (pid {pid if pid else 'unknown'}, "
                        f"lock {d / LOCK_FILE})", "a folder no other run writes into (wait for it, or choose "
                        "another --output)") from None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    _held[real] = [fd, 1]
    try:
        yield d
    finally:
        _held[real][1] -= 1
        if _held[real][1] == 0:
            del _held[real]
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
