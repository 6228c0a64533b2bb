"""Checkpoints: a round of files from which a run continues exactly (crash-safe runs).

A round writes ``results.npz``, ``summary.json`` and ``case.toml`` (the records so far, the run's
metadata and the case: :meth:`Results.save`), then ``checkpoint.npz``, which is
:meth:`State.save` of the state after the round's step and nothing else.  Each file is written
to a temporary name and renamed (atomic on POSIX).  A reader (:func:`read_checkpoint`) trusts the
state file and takes the records up to its time from results.npz, so a crash between the two
renames loses nothing: the records of a later step are dropped, and the next round rewrites them.

The kept factors of the solvers are dropped at each checkpoint step (whether or not files are
written), so an uninterrupted run and a resumed one take the same iterations and agree to
round-off.
"""
from pathlib import Path

from ..errors import CaseError
from ..state import State
from .results import load_results

STATE_FILE = "checkpoint.npz"


def write_checkpoint(directory, state: State, partial_results) -> Path:
    """Write one round into ``directory``: the partial results, then the state."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    partial_results.save(d, figure=False)
    state.save(d / STATE_FILE)
    return d


def read_checkpoint(directory):
    """(case TOML path, State, Results so far) of ``directory``'s last round; the results hold the
    records up to the state's time and the run's metadata (kind, coupling, device, t_end)."""
    d = Path(directory)
    if not (d / STATE_FILE).exists() or not (d / "case.toml").exists() or not (d / "results.npz").exists():
        raise CaseError("--resume", str(d), "a run directory with checkpoint.npz, results.npz and case.toml "
                        "(run with [output] checkpoint_every > 0)")
    state = State.load(d / STATE_FILE)
    return d / "case.toml", state, load_results(d)
