"""thermoflex-warp: rigid-flexible-thermal coupled dynamics of a satellite with flexible
solar-array plates in low Earth orbit.

Public API (DESIGN.md section 1): :func:`load_case`, :class:`Case`, :class:`Simulation`,
:class:`Results`, :func:`load_results`, :func:`modes`, :func:`stability`, :func:`sweep`; the seam
:func:`build_model` -> :class:`Model`, :class:`State` (docs/architecture.md).  Names are imported on first use, so that
``import thermoflex_warp.environment.orbit`` (or a Dask worker loading the kernels) stays light.
"""
import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "Case": "config.case", "CaseError": "errors", "ConvergenceError": "errors",
    "load_case": "config.case", "list_cases": "config.case",
    "Simulation": "simulation", "Results": "io.results", "load_results": "io.results",
    "modes": "analysis.modes", "stability": "analysis.stability", "sweep": "sweeps",
    "Model": "model", "build_model": "model", "State": "state",
    "keep_freed_memory": "host_memory",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name):
    if name in _EXPORTS:
        module = importlib.import_module(f".{_EXPORTS[name]}", __name__)
        return getattr(module, name)
    raise AttributeError(f"module 'thermoflex_warp' has no attribute {name!r}")


def __dir__():
    return __all__
