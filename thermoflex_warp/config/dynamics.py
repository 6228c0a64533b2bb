"""The structural-dynamics sections of a case: ``[structure]``, ``[damping]`` and ``[[load]]``.

Same conventions as :mod:`thermoflex_warp.config.schema` (frozen dataclasses whose fields are
the TOML keys, each with its check and unit).  The keys that need the plates (a per-plate list
longer than the plates, a load on a plate that does not exist, a reduced model with fewer
modes than a list) are checked with the whole case (:func:`check_dynamics`).
"""
from __future__ import annotations

from dataclasses import dataclass

from .schema import REQUIRED, CaseError, _checker, _f, _is_number, _to_float, boolean, choice, int_within, unit_vector, within

__all__ = ["StructureSection", "DampingSection", "LoadSection", "LOAD_TYPES", "LOAD_PROFILES",
           "check_dynamics", "per_plate"]

MAX_MODES = 1000

_RATIOS = f"a number in [0, 1) [-], or a list of 1..{MAX_MODES} such numbers (one per clamped mode)"


@_checker(_RATIOS)
def modal_ratios(v, key):
    """One damping ratio for every damped mode (a float) or one per mode (a tuple)."""
    def one(x):
        x = _to_float(x, key, _RATIOS)
        if not 0.0 <= x < 1.0:
            raise CaseError(key, v, "out of range", _RATIOS)
        return x
    if _is_number(v):
        return one(v)
    if not isinstance(v, (list, tuple)) or not 1 <= len(v) <= MAX_MODES:
        raise CaseError(key, v, "expected a number or a list of numbers", _RATIOS)
    return tuple(one(x) for x in v)


def _modal_lists(limit, unit):
    allowed = (f"a list of numbers in [-{limit:g}, {limit:g}] [{unit} of tip motion] (plate 0, mode by mode), "
               f"or a list of such lists (plate by plate)")

    @_checker(allowed)
    def check(v, key):
        if not isinstance(v, (list, tuple)) or not v:
            raise CaseError(key, v, "expected a non-empty list", allowed)
        rows = v if all(isinstance(r, (list, tuple)) for r in v) else [v]
        out = []
        for row in rows:
            if not isinstance(row, (list, tuple)) or len(row) > MAX_MODES:
                raise CaseError(key, v, "expected numbers, or lists of numbers (not a mix)", allowed)
            vals = tuple(_to_float(x, key, allowed) for x in row)
            if any(abs(x) > limit for x in vals):
                raise CaseError(key, v, "out of range", allowed)
            out.append(vals)
        return tuple(out)
    return check


@dataclass(frozen=True, kw_only=True)
class StructureSection:
    """[structure]: geometric stiffening on/off; modes = 0 full FE model, N > 0 reduced; the initial
    elastic state in clamped modes (per plate, per mode: metres and m/s of tip motion, docs/structure.md
    'Initial state'; absent: the static thermal deflection at rest, as before)."""
    geometric_stiffening: bool = _f(True, boolean)
    modes: int = _f(0, int_within(0, MAX_MODES))
    initial_modal_amplitude: tuple | None = _f(None, _modal_lists(100.0, "m"))
    initial_modal_velocity: tuple | None = _f(None, _modal_lists(1e3, "m/s"))


@dataclass(frozen=True, kw_only=True)
class DampingSection:
    """[damping]: Rayleigh damping C = a_M M + b_K K, plus modal damping ratios zeta_i of the plates'
    clamped modes (2 zeta_i omega_i in modal coordinates; absent: Rayleigh only).  One number applies to
    the ``modal_count`` lowest clamped modes of every plate, a list to as many modes as it has."""
    rayleigh_mass: float = _f(0.0, within(0.0, 1e3, "1/s"))
    rayleigh_stiffness: float = _f(0.0, within(0.0, 100.0, "s"))
    modal_ratios: float | tuple | None = _f(None, modal_ratios)
    modal_count: int = _f(10, int_within(1, MAX_MODES, "modes"))

    def ratios(self):
        """The damping ratio of each damped clamped mode, lowest first (a list; empty without modal damping)."""
        if self.modal_ratios is None:
            return []
        if isinstance(self.modal_ratios, tuple):
            return list(self.modal_ratios)
        return [self.modal_ratios] * int(self.modal_count)


LOAD_TYPES = ("hub_force", "hub_torque", "plate_force")
LOAD_PROFILES = ("step", "pulse", "ramp", "tabulated")
_TIMES = "a list of 2..10000 increasing times [s]"
_VALUES = "a list of finite numbers [-], one per time (multiplies amplitude)"


@_checker(_TIMES)
def _times(v, key):
    if not isinstance(v, (list, tuple)) or not 2 <= len(v) <= 10000:
        raise CaseError(key, v, "expected a list of at least 2 times", _TIMES)
    out = tuple(_to_float(x, key, _TIMES) for x in v)
    if any(b <= a for a, b in zip(out, out[1:])):
        raise CaseError(key, v, "not increasing", _TIMES)
    return out


@_checker(_VALUES)
def _values(v, key):
    if not isinstance(v, (list, tuple)) or not 2 <= len(v) <= 10000:
        raise CaseError(key, v, "expected a list of numbers", _VALUES)
    return tuple(_to_float(x, key, _VALUES) for x in v)


_POINT = "2 numbers (x, y) [m, plate axes]: 0 <= x <= length, |y| <= width/2"


@_checker(_POINT)
def _point(v, key):
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise CaseError(key, v, "expected a list of 2 numbers", _POINT)
    return tuple(_to_float(x, key, _POINT) for x in v)


@dataclass(frozen=True, kw_only=True)
class LoadSection:
    """[[load]]: an external load, ``amplitude`` [N or N m] times a time profile along ``direction``:
    a force at the hub centre or a torque on the hub (hub axes), or a force at a plate point
    (``plate``, ``point`` and ``direction`` in plate axes).  Profiles: "step" (1 from t0), "pulse" (1 on
    [t0, t0 + duration)), "ramp" (0 at t0 to 1 at t0 + duration, then 1), "tabulated" (``values`` at
    ``times``, linear between them, the end values held outside)."""
    type: str = _f(REQUIRED, choice(*LOAD_TYPES))
    amplitude: float = _f(REQUIRED, within(-1e9, 1e9, "N or N m"))
    direction: tuple = _f(REQUIRED, unit_vector())
    profile: str = _f("step", choice(*LOAD_PROFILES))
    t0: float = _f(0.0, within(0.0, 1e9, "s"))
    duration: float | None = _f(None, within(0.0, 1e9, "s", open_lo=True))
    times: tuple | None = _f(None, _times)
    values: tuple | None = _f(None, _values)
    plate: int | None = _f(None, int_within(0, 10000))
    point: tuple | None = _f(None, _point)

    def _cross_check(self, path):
        need = {"pulse": ("duration",), "ramp": ("duration",), "tabulated": ("times", "values")}.get(self.profile, ())
        for name in ("duration", "times", "values"):
            given = getattr(self, name) is not None
            if name in need and not given:
                raise CaseError(f"{path}.{name}", reason=f'missing required key (profile = "{self.profile}")',
                                allowed=_TIMES if name == "times" else _VALUES if name == "values" else "(0, 1e9] [s]")
            if given and name not in need:
                raise CaseError(f"{path}.{name}", getattr(self, name), f'not used by profile = "{self.profile}"',
                                "absent", show_value=False)
        if self.profile == "tabulated" and len(self.times) != len(self.values):
            raise CaseError(f"{path}.values", self.values, f"{len(self.values)} values for {len(self.times)} times",
                            _VALUES, show_value=False)
        on_plate = self.type == "plate_force"
        for name, allowed in (("plate", "a plate index 0.."), ("point", _POINT)):
            if on_plate and getattr(self, name) is None:
                raise CaseError(f"{path}.{name}", reason='missing required key (type = "plate_force")', allowed=allowed)
            if not on_plate and getattr(self, name) is not None:
                raise CaseError(f"{path}.{name}", getattr(self, name), f'not used by type = "{self.type}"', "absent")
        return self


def per_plate(rows, n_plates):
    """A [plate][mode] table padded with empty rows to n_plates plates."""
    rows = list(rows or ())
    return [tuple(rows[i]) if i < len(rows) else () for i in range(n_plates)]


def check_dynamics(structure, loads, plates, n_wings=None):
    """The checks of [structure] and [[load]] that need the plates (CaseError naming the key);
    ``n_wings`` the structure's flexible bodies (each [[plate]] and each [[wing]]; default one a plate):
    the initial modal state has one list a body."""
    n = len(plates)
    nb = n if n_wings is None else n_wings
    for name in ("initial_modal_amplitude", "initial_modal_velocity"):
        rows = getattr(structure, name)
        if rows is None:
            continue
        key = f"structure.{name}"
        if len(rows) > nb:
            what = "plate(s)" if nb == n else "flexible bodies ([[plate]]s and [[wing]]s)"
            raise CaseError(key, [list(r) for r in rows], f"{len(rows)} lists for {nb} {what}",
                            f"at most {nb} lists (one per {'plate' if nb == n else '[[plate]] or [[wing]]'})")
        longest = max(len(r) for r in rows)
        if structure.modes and longest > structure.modes:
            raise CaseError(key, [list(r) for r in rows], f"{longest} modes for a reduced model of "
                            f"{structure.modes} (structure.modes)", f"at most {structure.modes} modes a plate")
    for k, ld in enumerate(loads):
        if ld.type != "plate_force":
            continue
        if ld.plate >= n:
            raise CaseError(f"load.{k}.plate", ld.plate, "no such plate", f"a plate index 0..{n - 1}")
        p = plates[ld.plate]
        x, y = ld.point
        if not (0.0 <= x <= p.length and abs(y) <= 0.5 * p.width):
            raise CaseError(f"load.{k}.point", list(ld.point), "outside the plate",
                            f"0 <= x <= {p.length:g}, |y| <= {0.5 * p.width:g} [m, plate axes]")
