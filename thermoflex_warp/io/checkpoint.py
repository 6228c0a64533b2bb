"""Checkpoints: a round of files from which a run continues exactly (crash-safe runs).

A round (io/rounds.py) holds ``results.npz``, ``summary.json`` and ``case.toml`` (the records so
far, the run's metadata and the case: :meth:`Results.save`) and ``checkpoint.npz``
(:meth:`State.save` of the state after the round's step), committed by ``manifest.json``
written last.  :func:`read_checkpoint` reads only the committed round, each file checked against
the manifest, and refuses a damaged folder with a :class:`CaseError` on ``--resume`` saying what
is wrong (never a BadZipFile or a broadcast error).

The kept factors of the solvers are dropped at each checkpoint step (whether or not files are
written), so an uninterrupted run and a resumed one take the same iterations and agree to
round-off.
"""
import zipfile
from pathlib import Path

from ..errors import CaseError
from ..state import State
from .results import load_results
from .rounds import IncompleteRunError, committed_files

STATE_FILE = "checkpoint.npz"
AGAIN = "start the run again without --resume"


def write_checkpoint(directory, state: State, partial_results) -> Path:
    """Write one checkpoint round into ``directory``: the partial results and the state, then the manifest."""
    return partial_results.save(directory, figure=False, state=state, final=False)


def refuse(directory, what):
    """The CaseError of a folder that cannot be resumed."""
    return CaseError("--resume", str(directory), what, AGAIN, detail=f"{what}; {AGAIN}")


def read_checkpoint(directory, need_state=True):
    """(case TOML path, State or None, Results so far, manifest or None) of ``directory``'s
    committed round; the results hold the records up to the state's time and the run's metadata
    (kind, coupling, device, t_end).  CaseError("--resume") for a folder that is not a run, holds
    no committed round, or whose files are damaged."""
    d = Path(directory)
    if not d.is_dir():
        raise refuse(d, "not a folder")
    try:
        files, manifest = committed_files(d, require=("results.npz", "case.toml"))
    except IncompleteRunError as exc:
        raise refuse(d, exc.what) from None
    if manifest is None and not {STATE_FILE, "results.npz", "case.toml"} <= set(files):
        raise refuse(d, "not a run folder with checkpoint.npz, results.npz and case.toml "
                     "(runs keep checkpoints with [output] checkpoint_every > 0)")
    state = None
    if STATE_FILE in files:
        try:
            state = State.load(files[STATE_FILE])
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            raise refuse(d, f"checkpoint.npz does not load ({type(exc).__name__}: {exc})") from None
    elif need_state:
        raise refuse(d, f"round {manifest.get('round')} has no checkpoint.npz (the run kept no state: "
                     "[output] checkpoint_every = 0, or it stopped with a failure)")
    try:
        partial = load_results(d)
    except IncompleteRunError as exc:
        raise refuse(d, exc.what) from None
    if "time" not in partial:
        raise refuse(d, "results.npz has no time array")
    return files["case.toml"], state, partial, manifest
