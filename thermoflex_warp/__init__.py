"""thermoflex-warp: rigid-flexible-thermal coupled dynamics of a satellite with flexible
solar-array plates in low Earth orbit.

Public API (DESIGN.md section 1): :func:`load_case`, :class:`Case`, :class:`Simulation`,
:class:`Results`, :func:`load_results`, :func:`modes`, :func:`stability`.  Names are imported on first use, so that
``import thermoflex_warp.orbit`` (or a Dask worker loading the kernels) stays light.
"""
import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "Case": "config", "CaseError": "config", "load_case": "config", "list_cases": "config",
    "Simulation": "simulation", "Results": "results", "load_results": "results",
    "modes": "analysis", "stability": "stability",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name):
    if name in _EXPORTS:
        module = importlib.import_module(f".{_EXPORTS[name]}", __name__)
        return getattr(module, name)
    raise AttributeError(f"module 'thermoflex_warp' has no attribute {name!r}")


def __dir__():
    return __all__
