"""Solvers: each advances a State of a Model by one step.

Protocol (as Newton's ``Solver.step``): ``solver.step(model, state, dt) -> State`` (a new State;
the given one is not changed), ``solver.reset_caches()`` (drop kept factors and device copies:
the next step is computed as a fresh solver would), ``solver.iterations`` (Newton iterations of
the last step), ``solver.kind`` (the run kind).  Three kinds: :class:`CoupledSolver`,
:class:`ThermalSolver` (thermal-only), :class:`MechanicalSolver` (mechanical-only).
"""
from .coupled import CoupledSolver
from .mechanical import MechanicalSolver
from .thermal import ThermalSolver

SOLVERS = {"coupled": CoupledSolver, "thermal-only": ThermalSolver, "mechanical-only": MechanicalSolver}


def make_solver(model):
    """The solver of ``model.kind``."""
    return SOLVERS[model.kind](model)


__all__ = ["CoupledSolver", "MechanicalSolver", "SOLVERS", "ThermalSolver", "make_solver"]
