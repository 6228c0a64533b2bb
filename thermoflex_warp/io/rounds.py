"""Rounds of files: what a reader of a run folder may trust (docs/reliability.md).

A *round* is one consistent set of a run's files: ``results.npz``, ``summary.json``, ``case.toml``
and, where the run keeps one, ``checkpoint.npz`` (:meth:`State.save`).  It is committed by
``manifest.json``, written last and atomically::

    {"format": "thermoflex-manifest/1", "round": N, "final": bool, "completed": bool,
     "t": ..., "step": ..., "records": ..., "files": {"results.npz": {"size": ..., "sha256": ...}, ...},
     "views": ["summary.png", ...]}

Writing round N (:func:`write_round`):

1. each file of the round is written to its *staged* name ``<stem>.round-N<suffix>``
   (``results.round-7.npz``), itself through a temporary name and a rename (io/atomic.py);
2. ``manifest.json`` naming round N, with each file's size and SHA-256, replaces the previous
   manifest (the commit);
3. each staged file is renamed over its contract name (``results.round-7.npz`` -> ``results.npz``).

Derived views (``summary.png``, ``fields.xdmf``) are drawn at their own names between steps 1
and 2 (so a final manifest means they are there too); readers do not check them.

Until step 2 the previous manifest and the previous files at their contract names are untouched
(the staged files are extra); from step 2 on, each file of round N is at its staged name or at
its contract name, and a reader (:func:`committed_files`) takes whichever of the two matches the
manifest's size and hash.  So after a kill -9 at any moment a reader sees round N-1 or round N,
whole.  :func:`tidy` (at the next start, under the folder's lock) finishes the renames of a
committed round, removes the staged files of an uncommitted one and the temporary files of dead
processes.

A folder without ``manifest.json`` (written by ``Results.save`` of an older version) is read as
it is; a manifest with no files (``begin``: a run started here and has committed nothing yet)
makes every reader refuse.
"""
import hashlib
import json
import os
import re
import time
from pathlib import Path

from .atomic import atomic_write_bytes

MANIFEST = "manifest.json"
FORMAT = "thermoflex-manifest/1"
#: the files of a round, in write order (the state file last of the data)
ROUND_FILES = ("results.npz", "summary.json", "case.toml", "checkpoint.npz")

_STAGED = re.compile(r"^(?P<stem>.+)\.round-(?P<n>\d+)(?P<suffix>\.[A-Za-z0-9]+)?$")
_TMP = re.compile(r"\.(?P<pid>\d+)\.tmp")


class IncompleteRunError(ValueError):
    """A run folder whose files do not form a committed round (``where``: the folder)."""

    def __init__(self, where, what):
        super().__init__(f"{where}: {what}")
        self.where, self.what = str(where), what


def staged_name(name, n):
    """``results.npz`` of round 7 -> ``results.round-7.npz``."""
    p = Path(name)
    return f"{p.stem}.round-{n}{p.suffix}"


def digest(path):
    """(size [bytes], SHA-256 hex) of a file."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
            size += len(block)
    return size, h.hexdigest()


def read_manifest(directory):
    """The manifest of ``directory`` as a dict, None where there is none; IncompleteRunError where
    it does not parse (it is written atomically, so only an outside edit does that)."""
    p = Path(directory) / MANIFEST
    try:
        text = p.read_text()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise IncompleteRunError(directory, f"{MANIFEST} cannot be read ({exc.strerror})") from None
    try:
        m = json.loads(text)
    except ValueError:
        m = None
    if not _well_formed(m):
        raise IncompleteRunError(directory, f"{MANIFEST} is not a thermoflex manifest (damaged or edited)")
    return m


def _well_formed(m):
    """A manifest of this format: an integer round and, per file, an integer size and a sha256."""
    if not isinstance(m, dict) or m.get("format") != FORMAT or not isinstance(m.get("files"), dict):
        return False
    if not isinstance(m.get("round"), int) or isinstance(m.get("round"), bool):
        return False
    return all(isinstance(f, dict) and isinstance(f.get("size"), int) and isinstance(f.get("sha256"), str)
               and re.fullmatch(r"[0-9a-f]{64}", f["sha256"]) is not None for f in m["files"].values())


def _write_manifest(d, manifest):
    atomic_write_bytes(d / MANIFEST, json.dumps(manifest, indent=1).encode())


def begin(directory):
    """Mark ``directory`` as holding a run that has committed nothing yet (a fresh run starting
    over an older one's files: those are no longer a round of this folder)."""
    d = Path(directory)
    old = read_manifest_quiet(d)
    n = int(old.get("round", 0)) if old else 0
    _write_manifest(d, {"format": FORMAT, "round": n, "final": False, "completed": False, "t": 0.0, "step": 0,
                        "records": 0, "files": {}, "views": []})


def read_manifest_quiet(d):
    try:
        return read_manifest(d)
    except IncompleteRunError:
        return None


def write_round(directory, writers, info, views=()):
    """Write one round into ``directory``: ``writers`` is a list of (contract name, write(path)),
    ``info`` the manifest's fields (final, completed, t, step, records), ``views`` a list of
    (name, write(path)) drawn before the commit, unchecked.  Returns the round number."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    old = read_manifest_quiet(d)
    n = (int(old.get("round", 0)) if old else 0) + 1
    files = {}
    for name, write in writers:                       # 1. staged files
        staged = d / staged_name(name, n)
        write(staged)
        size, sha = digest(staged)
        files[name] = {"size": size, "sha256": sha}
    for name, write in views:                         # views (not checked by readers)
        write(d / name)
    _write_manifest(d, {"format": FORMAT, "round": n, **info, "files": files,      # 2. the commit
                        "views": [name for name, _ in views]})
    for name in files:                                # 3. contract names
        os.replace(d / staged_name(name, n), d / name)
    return n


def committed_files(directory, require=(), read=False, attempts=20):
    """{contract name: path holding that file of the committed round} of ``directory`` (the staged
    or the contract name, whichever matches the manifest), and the manifest (None: a folder
    without one, whose files are taken as they are).  ``read=True``: the files' bytes instead of
    their paths, checked as read (safe beside a writer: a round committed meanwhile is read
    again).  IncompleteRunError where a file named in ``require`` is missing or a file of the
    round disagrees with the manifest."""
    d = Path(directory)
    for attempt in range(attempts):
        m = read_manifest(d)
        if m is None:
            out = {name: d / name for name in ROUND_FILES if (d / name).exists()}
            missing = [name for name in require if name not in out]
            if missing:
                raise IncompleteRunError(d, f"no {', '.join(missing)} (not a run folder)")
            return ({k: p.read_bytes() for k, p in out.items()} if read else out), None
        if not m["files"]:
            raise IncompleteRunError(d, "a run started here and committed no round yet (stopped before its "
                                     "first checkpoint)")
        out, bad = {}, None
        for name, want in m["files"].items():
            out[name] = _find(d, name, m.get("round", 0), want, read)
            if out[name] is None:
                bad = name
                break
        if bad is None:
            break
        if attempt + 1 < attempts and read_manifest_quiet(d) != m:
            time.sleep(0.002 * attempt)  # a writer committed a new round while this one was read
            continue
        raise IncompleteRunError(d, f"{bad} does not match {MANIFEST} (round {m.get('round')}): the file was "
                                 "damaged, edited or removed")
    for name in require:
        if name not in out:
            raise IncompleteRunError(d, f"round {m.get('round')} has no {name}")
    return out, m


def _find(d, name, n, want, read):
    """The path (or bytes) of ``name`` of round ``n`` that matches ``want`` (size, sha256), or None.
    The staged name first: a writer's renames go from it to the contract name, so a file moved
    while it is looked for is found at the second place."""
    for path in (d / staged_name(name, n), d / name):
        try:
            if path.stat().st_size != want["size"]:
                continue
            if read:
                data = path.read_bytes()
                if len(data) == want["size"] and hashlib.sha256(data).hexdigest() == want["sha256"]:
                    return data
            elif digest(path)[1] == want["sha256"]:
                return path
        except OSError:
            continue
    return None


def is_complete(directory) -> bool:
    """True when ``directory`` holds a completed run: a final manifest, ``completed``, every file of
    the round whole (what the sweep asks before skipping a point)."""
    try:
        files, m = committed_files(directory, require=("results.npz", "summary.json"))
    except (IncompleteRunError, OSError):
        return False
    return m is not None and bool(m.get("final")) and bool(m.get("completed"))


def _pid_alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def tidy(directory):
    """At a run's start, under the folder's lock: finish the renames of the committed round, remove
    staged files of uncommitted rounds and temporary files (``*.<pid>.tmp*``) of dead processes."""
    d = Path(directory)
    m = read_manifest_quiet(d)
    n = int(m.get("round", 0)) if m else None
    for p in d.iterdir():
        t = _TMP.search(p.name)
        if t and int(t["pid"]) != os.getpid() and not _pid_alive(int(t["pid"])):
            p.unlink(missing_ok=True)
            continue
        s = _STAGED.match(p.name)
        if s is None or not p.is_file():
            continue
        name = s["stem"] + (s["suffix"] or "")
        if m is not None and int(s["n"]) == n and name in m["files"]:
            want = m["files"][name]
            if p.stat().st_size == want["size"] and digest(p)[1] == want["sha256"]:
                os.replace(p, d / name)
                continue
        p.unlink(missing_ok=True)
