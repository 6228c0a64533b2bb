"""Run results: arrays named so that a user never needs the source, and their files.

``DIR/results.npz`` (arrays below), ``DIR/summary.json`` (case, versions, device, wall
time, conventions, units, peaks), ``DIR/summary.png`` and ``DIR/case.toml``, written as one
round committed by ``DIR/manifest.json`` (io/rounds.py): a reader sees the previous round or
the new one, whole, whatever moment a crash came.
"""
import io
import json
import platform
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..constants import RUN_KINDS
from .atomic import atomic_savez, atomic_write_bytes
from .rounds import IncompleteRunError, committed_files, write_round

ALL = RUN_KINDS
THERMAL = tuple(k for k in RUN_KINDS if k != "mechanical-only")   # run kinds with temperatures and fluxes
MECHANICAL = tuple(k for k in RUN_KINDS if k != "thermal-only")   # run kinds with a flexible structure


@dataclass(frozen=True)
class Array:
    """One array of results.npz: its unit, shape and meaning (summary.json lists them), the run
    kinds that record it, and how the recorder computes one row of it from a record point ``r``
    (``recorder.RecordPoint``: the model and the state at one record time, with the quantities
    that several arrays share computed once).  ``per_plate``: one array a plate, named with its
    index for ``{i}``, ``value(r, i)``.  ``option = "fields"``: only with ``[output] fields``.
    ``static``: written once (no time axis), ``value(r, i)`` of the model alone.  ``applies``:
    a per-plate row only for the plates where ``applies(model, i)`` is true (a row of the whole
    model only where ``applies(model, 0)`` is)."""

    unit: str
    shape: str
    meaning: str
    kinds: tuple = ALL
    value: Callable | None = None
    per_plate: bool = False
    option: str | None = None
    static: bool = False
    dtype: str = "float64"
    #: per-plate rows recorded only where ``applies(model, i)`` (None: every plate)
    applies: Callable | None = None

    def names(self, name, n_plates):
        return [name.format(i=i) for i in range(n_plates)] if self.per_plate else [name]


#: every array of results.npz; "plate" = last axis indexes the plates.  Adding an output array is
#: adding a row here (and, where no quantity of the record point gives it yet, a property there).
ARRAYS = {
    "time": Array("s", "(time,)", "time since the start of the run", value=lambda r: r.t),
    "tip_deflection": Array("m", "(time, plate)", "normal deflection at the free-edge midpoint, plate axes",
                            MECHANICAL, lambda r: r.tip_deflections),
    "root_force": Array("N", "(time, wing, 3)", "force the hub applies to each wing at its root (a [[plate]]: a "
                        "one-panel wing; [[plate]]s first, then the [[wing]]s), wing axes", MECHANICAL,
                        lambda r: r.joint_loads[0]),
    "root_moment": Array("N m", "(time, wing, 3)", "moment the hub applies to each wing at its root, about the "
                         "root point, wing axes", MECHANICAL, lambda r: r.joint_loads[1]),
    "hinge_moment": Array("N m", "(time, hinge)", "moment about each hinge line (the wing's y axis) that the inboard "
                          "side applies to the panels outboard of it; one joint at each [[wing.panel]]'s inboard "
                          "edge, wing by wing, inboard first (a line hinge: k_h d + c_h d', d = w_x,out - w_x,in)",
                          MECHANICAL, lambda r: r.joint_loads[2],
                          applies=lambda model, i: model.structure is not None and model.structure.n_hinges > 0),
    "drive_angle": Array("rad", "(time, wing)", "each wing's drive angle about its span (drive) axis, from the "
                         "case's normal_axis (0 for a [[plate]])", value=lambda r: r.drive_angle,
                         applies=lambda model, i: bool(model.case.wings)),
    "drive_torque": Array("N m", "(time, wing)", "torque each wing's drive applies to the wing about the drive "
                          "axis (its reaction acts on the hub): root_moment's span component", MECHANICAL,
                          lambda r: r.joint_loads[1][:, 0], applies=lambda model, i: bool(model.case.wings)),
    "attitude_quaternion": Array("-", "(time, 4)", "[x, y, z, w], scalar last, maps hub axes to inertial axes",
                                 value=lambda r: r.quaternion),
    "angular_velocity": Array("rad/s", "(time, 3)", "hub angular velocity, hub axes", value=lambda r: r.angular_velocity),
    "attitude_error_deg": Array("deg", "(time,)", "rotation of the hub away from its nominal attitude",
                                value=lambda r: r.attitude_error_deg),
    "angular_momentum": Array("N m s", "(time, 3)", "total, about the system centre of mass, inertial axes",
                              value=lambda r: r.angular_momentum),
    "linear_momentum": Array("N s", "(time, 3)",
                             "total linear momentum, inertial axes (zero: the frame follows the centre of mass)",
                             MECHANICAL, lambda r: r.linear_momentum),
    "newton_iterations": Array("-", "(time,)", "Newton iterations of the step that ended at this record",
                               value=lambda r: r.iterations, dtype="int32"),
    "illumination": Array("-", "(time,)", "illuminated fraction of the solar disc (0 umbra, 1 sunlit)",
                          THERMAL, lambda r: r.environment.f_sun),
    "panel_illuminated_fraction": Array("-", "(time, plate)", "sunlit share of each plate's cell-face area: the "
                                        "face faces the sun and neither the hub box nor a panel hides it (ray "
                                        "cast per quadrature point; the Earth's shadow is `illumination`, apart)",
                                        THERMAL, lambda r: r.panel_illuminated_fraction,
                                        applies=lambda model, i: model.shadow is not None),
    "cell_pointing_error_deg": Array("deg", "(time, wing)", "angle between each wing's cell-face normal "
                                     "(undeformed, computed attitude) and the sun direction", THERMAL,
                                     lambda r: r.cell_pointing_error_deg),
    "tip_temperature_mean": Array("K", "(time, plate)", "T0 at the free-edge midpoint", THERMAL,
                                  lambda r: r.tip_T0),
    "tip_temperature_difference": Array("K", "(time, plate)", "T_top - T_bottom = h T1 at the free-edge midpoint",
                                        THERMAL, lambda r: r.tip_dT),
    "temperature_max": Array("K", "(time, plate)", "hottest face temperature over each plate's nodes", THERMAL,
                             lambda r: r.face_extremes[0]),
    "temperature_min": Array("K", "(time, plate)", "coldest face temperature over each plate's nodes", THERMAL,
                             lambda r: r.face_extremes[1]),
    "tip_flux_solar": Array("W/m^2", "(time, 2, plate)", "absorbed direct sunlight as heat, face axis (top, bottom)",
                            THERMAL, lambda r: r.tip_fluxes[:, 0:2].T),
    "tip_flux_albedo": Array("W/m^2", "(time, 2, plate)", "absorbed Earth-reflected sunlight as heat, (top, bottom)",
                             THERMAL, lambda r: r.tip_fluxes[:, 2:4].T),
    "tip_flux_ir": Array("W/m^2", "(time, 2, plate)", "absorbed Earth infrared, (top, bottom)", THERMAL,
                         lambda r: r.tip_fluxes[:, 4:6].T),
    "nodal_T0_plate{i}": Array("K", "(time, node)", "mean temperature at each node of plate i ([output] fields)",
                               THERMAL, lambda r, i: r.plate_T0_T1(i)[0], per_plate=True, option="fields"),
    "nodal_T1_plate{i}": Array("K/m", "(time, node)", "through-thickness gradient at each node of plate i (the "
                               "least-squares linear fit of a layered profile)",
                               THERMAL, lambda r, i: r.plate_T0_T1(i)[1], per_plate=True, option="fields"),
    "nodal_Tz_plate{i}": Array("K", "(time, node, layer interface)", "layered through-thickness model: the "
                               "temperature at each interface of plate i, top face first",
                               THERMAL, lambda r, i: r.plate_T_layers(i), per_plate=True, option="fields",
                               applies=lambda model, i: model.thermal.plates[i].stack.kind != "linear"),
    "element_flux_plate{i}": Array("W/m^2", "(time, element, 6)",
                                   "absorbed fluxes, element means: solar, albedo, IR x (top, bottom), plate i",
                                   THERMAL, lambda r, i: r.element_fluxes(i), per_plate=True, option="fields"),
    "element_sunlit_plate{i}": Array("-", "(time, element, 2)", "sunlit share of each element's (top, bottom) "
                                     "face of plate i, from its quadrature points' rays (self-shadowing on; the "
                                     "Earth's shadow apart)", THERMAL, lambda r, i: r.element_sunlit(i),
                                     per_plate=True, option="fields", applies=lambda model, i: model.shadow is not None),
    "quadrature_sunlit_plate{i}": Array("-", "(time, element, point, 2)", "sunlit indicator of the (top, bottom) "
                                        "face at each quadrature point of plate i: 1 lit, 0 shadowed or facing away "
                                        "(self-shadowing on; the Earth's shadow apart)", THERMAL,
                                        lambda r, i: r.quadrature_sunlit(i), per_plate=True, option="fields",
                                        applies=lambda model, i: model.shadow is not None),
    "mesh_quadrature_plate{i}": Array("-", "(point, 2)", "reference coordinates (s, t) in [0, 1]^2 of the quadrature "
                                      "points in each element of plate i (corner 0 at (0, 0), counter-clockwise)",
                                      value=lambda r, i: r.mesh(i).quadrature[0], per_plate=True, option="fields",
                                      static=True, applies=lambda model, i: model.shadow is not None),
    "nodal_displacement_plate{i}": Array("m", "(time, node, 3)", "(u, v, w) at each node of plate i, plate axes",
                                         MECHANICAL, lambda r, i: r.nodal_displacement(i), per_plate=True,
                                         option="fields"),
    "mesh_nodes_plate{i}": Array("m", "(node, 3)", "undeformed node positions of plate i, hub axes",
                                 value=lambda r, i: r.mesh(i).to_hub(r.mesh(i).nodes), per_plate=True,
                                 option="fields", static=True),
    "mesh_cells_plate{i}": Array("-", "(element, 4)", "node indices of each element of plate i (counter-clockwise "
                                 "seen from the top face)", value=lambda r, i: r.mesh(i).connectivity,
                                 per_plate=True, option="fields", static=True, dtype="int64"),
    "mesh_axes_plate{i}": Array("-", "(3, 3)", "plate i's axes in hub axes: columns x (span), y, z (top normal); "
                                "v_hub = axes @ v_plate", value=lambda r, i: r.mesh(i).C_BP, per_plate=True,
                                option="fields", static=True),
    "mesh_thickness_plate{i}": Array("m", "()", "thickness of plate i", value=lambda r, i: r.plate(i).thickness,
                                     per_plate=True, option="fields", static=True),
}


def describe(name):
    """The :class:`Array` row of a results array name (per-plate names matched by their pattern), or None."""
    if name in ARRAYS:
        return ARRAYS[name]
    for pattern, row in ARRAYS.items():
        if row.per_plate:
            head, tail = pattern.split("{i}")
            mid = name[len(head):len(name) - len(tail)] if name.startswith(head) and name.endswith(tail) else ""
            if mid.isdigit():
                return row
    return None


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
        rows = {k: describe(k) for k in self.arrays}
        s["arrays"] = {k: {"unit": r.unit, "shape": r.shape, "meaning": r.meaning} if r is not None
                       else {"shape": str(v.shape)} for k, v in self.arrays.items() for r in [rows[k]]}
        return jsonable(s)

    def save(self, directory, figure=True, state=None, final=True) -> Path:
        """Write one round into ``directory`` (io/rounds.py): results.npz, summary.json, case.toml
        and, given ``state``, checkpoint.npz (``state.save``), then the manifest naming them
        (``final``: the run's last round, not a checkpoint).  With ``figure``: summary.png (and
        fields.xdmf where the fields were recorded).  Returns the folder."""
        d = Path(directory)
        summary = json.dumps(self.summary(), indent=2).encode()
        writers = [("results.npz", lambda p: atomic_savez(p, self.arrays)),
                   ("summary.json", lambda p: atomic_write_bytes(p, summary))]
        if self.case_toml is not None:
            writers.append(("case.toml", lambda p: atomic_write_bytes(p, self.case_toml.encode())))
        if state is not None:
            writers.append(("checkpoint.npz", state.save))
        views = []
        if figure:
            from .plotting import summary_figure
            views.append(("summary.png", lambda p: summary_figure(self, p)))
            if any(k.startswith("mesh_nodes_plate") for k in self.arrays):
                views.append(("fields.xdmf", self._write_fields))
            if any(k.startswith("quadrature_sunlit_plate") for k in self.arrays):
                views.append(("shadow_points.xdmf", self._write_shadow_points))
        t = self.arrays.get("time")
        info = {"final": bool(final), "completed": bool(self.meta.get("completed", final)),
                "t": float(state.t) if state is not None else float(t[-1]) if t is not None and t.size else 0.0,
                "step": int(state.step) if state is not None else int(self.meta.get("steps", 0)),
                "records": int(t.size) if t is not None else 0}
        write_round(d, writers, info, views)
        return d

    def _write_shadow_points(self, path):
        from .fields import write_shadow_points
        if write_shadow_points(self, path) is None:
            import warnings
            warnings.warn("output.fields: meshio is not installed, so no shadow_points.xdmf; the sunlit "
                          "points are in results.npz (quadrature_sunlit_plate*)")

    def _write_fields(self, path):
        from .fields import write_xdmf
        if write_xdmf(self, path) is None:
            import warnings
            warnings.warn("output.fields: meshio is not installed, so no fields.xdmf "
                          "(pip install 'thermoflex-warp[paraview]'); the fields are in results.npz")


def load_results(directory) -> Results:
    """Read the committed round of a results directory written by :meth:`Results.save` (only the
    files its manifest names, each checked against its size and hash); IncompleteRunError where
    there is none or it does not load."""
    d = Path(directory)
    files, _ = committed_files(d, require=("results.npz",), read=True)
    try:
        with np.load(io.BytesIO(files["results.npz"])) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(files["summary.json"].decode()) if "summary.json" in files else {}
        case_toml = files["case.toml"].decode() if "case.toml" in files else None
    except (OSError, ValueError, EOFError, UnicodeDecodeError, zipfile.BadZipFile) as exc:
        raise IncompleteRunError(d, f"the results do not load ({type(exc).__name__}: {exc})") from None
    if not isinstance(meta, dict):
        raise IncompleteRunError(d, "summary.json is not a JSON object (damaged or edited)")
    for k in ("peaks", "conventions", "arrays"):
        meta.pop(k, None)
    return Results(arrays, meta, case_toml)
