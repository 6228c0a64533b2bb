"""Run results: arrays named so that a user never needs the source, and their files.

``DIR/results.npz`` (arrays below), ``DIR/summary.json`` (case, versions, device, wall
time, conventions, units, peaks), ``DIR/summary.png`` and ``DIR/case.toml``.  Files are
written to a temporary name and renamed (io/atomic.py), so a crash leaves the previous file or
the new one, never a torn file.
"""
import json
import platform
from pathlib import Path

import numpy as np

# the atomic writes live in io/atomic.py; re-exported here for io/checkpoint.py and bench.py
from .atomic import atomic_savez, atomic_write_bytes  # noqa: F401

# name -> (unit, shape, meaning); "plate" = last axis indexes the plates.
ARRAYS = {
    "time": ("s", "(time,)", "time since the start of the run"),
    "tip_deflection": ("m", "(time, plate)", "normal deflection at the free-edge midpoint, plate axes"),
    "tip_temperature_mean": ("K", "(time, plate)", "T0 at the free-edge midpoint"),
    "tip_temperature_difference": ("K", "(time, plate)", "T_top - T_bottom = h T1 at the free-edge midpoint"),
    "tip_flux_solar": ("W/m^2", "(time, 2, plate)", "absorbed direct sunlight as heat, face axis (top, bottom)"),
    "tip_flux_albedo": ("W/m^2", "(time, 2, plate)", "absorbed Earth-reflected sunlight as heat, (top, bottom)"),
    "tip_flux_ir": ("W/m^2", "(time, 2, plate)", "absorbed Earth infrared, (top, bottom)"),
    "illumination": ("-", "(time,)", "illuminated fraction of the solar disc (0 umbra, 1 sunlit)"),
    "temperature_max": ("K", "(time, plate)", "hottest face temperature over each plate's nodes"),
    "temperature_min": ("K", "(time, plate)", "coldest face temperature over each plate's nodes"),
    "attitude_quaternion": ("-", "(time, 4)", "[x, y, z, w], scalar last, maps hub axes to inertial axes"),
    "angular_velocity": ("rad/s", "(time, 3)", "hub angular velocity, hub axes"),
    "attitude_error_deg": ("deg", "(time,)", "rotation of the hub away from its nominal attitude"),
    "angular_momentum": ("N m s", "(time, 3)", "total, about the system centre of mass, inertial axes"),
    "linear_momentum": ("N s", "(time, 3)", "total linear momentum, inertial axes (zero: the frame follows the centre of mass)"),
    "newton_iterations": ("-", "(time,)", "Newton iterations of the step that ended at this record"),
    "nodal_T0_plate0": ("K", "(time, node)", "mean temperature at each node ([output] fields; one array per plate)"),
    "nodal_T1_plate0": ("K/m", "(time, node)", "through-thickness gradient at each node"),
    "nodal_displacement_plate0": ("m", "(time, node, 3)", "(u, v, w) at each node, plate axes"),
    "element_flux_plate0": ("W/m^2", "(time, element, 6)", "absorbed fluxes, element means: solar, albedo, IR x (top, bottom)"),
}

CONVENTIONS = {
    "inertial_axes": "orbit in the x-y plane; sun direction (cos beta, 0, sin beta); u = 0 orbit noon",
    "hub_axes": "origin at the hub centre of mass; 'nadir' attitude: +z to nadir, +x along the velocity",
    "plate_axes": "origin at the root-edge midpoint, x along the span, z the top-face normal, y = z cross x",
    "quaternion": "[x, y, z, w], scalar last, maps hub axes to inertial axes",
    "faces": "face axis of the tip_flux_* arrays: index 0 = top, 1 = bottom",
    "temperature_difference": "top minus bottom",
    "fluxes": "absorbed heat; the electrical share (electrical_efficiency) on the cell face removed",
}


#: summary peak -> (how, of which array), in the order of summary.json
PEAKS = (
    ("max_abs_tip_deflection_m", lambda x: np.max(np.abs(x)), "tip_deflection"),
    ("max_temperature_K", np.max, "temperature_max"),
    ("min_temperature_K", np.min, "temperature_min"),
    ("max_tip_temperature_K", np.max, "tip_temperature_mean"),
    ("min_tip_temperature_K", np.min, "tip_temperature_mean"),
    ("max_abs_tip_temperature_difference_K", lambda x: np.max(np.abs(x)), "tip_temperature_difference"),
    ("max_attitude_error_deg", np.max, "attitude_error_deg"),
)


def versions() -> dict:
    import scipy
    import warp

    from .. import __version__
    out = {"thermoflex_warp": __version__, "warp": warp.__version__, "numpy": np.__version__,
           "scipy": scipy.__version__, "python": platform.python_version()}
    try:
        import matplotlib
        out["matplotlib"] = matplotlib.__version__
    except ImportError:  # pragma: no cover
        pass
    return out


def jsonable(x):
    """x with numpy arrays and scalars made Python lists and numbers, tuples made lists and dict
    keys made strings (the one JSON-safe converter of the package)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


class Results:
    """Arrays of a run (``results.arrays[name]``, also ``results[name]``) plus its metadata."""

    def __init__(self, arrays: dict, meta: dict | None = None, case_toml: str | None = None):
        self.arrays = {k: np.asarray(v) for k, v in arrays.items()}
        self.meta = dict(meta or {})
        self.case_toml = case_toml

    def __getitem__(self, name):
        return self.arrays[name]

    def __contains__(self, name):
        return name in self.arrays

    def keys(self):
        return self.arrays.keys()

    @property
    def time(self):
        return self.arrays["time"]

    def peaks(self) -> dict:
        """Largest |tip deflection|, extreme temperatures, largest |temperature difference|, attitude error."""
        a = self.arrays
        out = {}
        for name, peak, of in PEAKS:
            if of in a and a[of].size:
                out[name] = float(peak(a[of]))
        return out

    def summary(self) -> dict:
        s = dict(self.meta)
        s["peaks"] = self.peaks()
        s["conventions"] = CONVENTIONS
        s["arrays"] = {k: {"unit": ARRAYS[k][0], "shape": ARRAYS[k][1], "meaning": ARRAYS[k][2]}
                       if k in ARRAYS else {"shape": str(v.shape)} for k, v in self.arrays.items()}
        return jsonable(s)

    def save(self, directory, figure=True) -> Path:
        """Write results.npz, summary.json (and summary.png) into ``directory``; returns it."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        atomic_savez(d / "results.npz", self.arrays)
        atomic_write_bytes(d / "summary.json", json.dumps(self.summary(), indent=2).encode())
        if self.case_toml is not None:
            atomic_write_bytes(d / "case.toml", self.case_toml.encode())
        if figure:
            from .plotting import summary_figure
            summary_figure(self, d / "summary.png")
            if any(k.startswith("mesh_nodes_plate") for k in self.arrays):
                from .fields import write_xdmf
                if write_xdmf(self, d / "fields.xdmf") is None:
                    import warnings
                    warnings.warn("output.fields: meshio is not installed, so no fields.xdmf "
                                  "(pip install 'thermoflex-warp[paraview]'); the fields are in results.npz")
        return d


def load_results(directory) -> Results:
    """Read a results directory written by :meth:`Results.save`."""
    d = Path(directory)
    with np.load(d / "results.npz") as z:
        arrays = {k: z[k] for k in z.files}
    meta = {}
    if (d / "summary.json").exists():
        meta = json.loads((d / "summary.json").read_text())
        for k in ("peaks", "conventions", "arrays"):
            meta.pop(k, None)
    case_toml = (d / "case.toml").read_text() if (d / "case.toml").exists() else None
    return Results(arrays, meta, case_toml)
