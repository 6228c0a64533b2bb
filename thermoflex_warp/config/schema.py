"""Schema of a case file: :class:`CaseError`, the checks, and the section dataclasses.

Each section is a frozen dataclass, named ``<Section>Section`` (``[orbit]`` -> OrbitSection, so
that no name clashes with a model class), whose fields are the TOML keys; a field's metadata
holds its check, a callable ``check(value, key) -> stored value`` that raises
:class:`CaseError` naming the dotted key, the value and the allowed range (with its
unit).  :func:`build_section` turns one TOML table into its dataclass.  ``[materials.NAME]``
(MaterialSection, three material types) lives in ``config/materials.py``; ``[structure]``,
``[damping]`` and ``[[load]]`` (the structural dynamics sections) in ``config/dynamics.py``.  Imports nothing of
the project but ``errors`` and ``constants`` (DESIGN.md section 3).
"""
from __future__ import annotations

import difflib
import math
import re
from dataclasses import MISSING, dataclass, field, fields, replace

import numpy as np

__all__ = [
    "CaseError", "OrbitSection", "EnvironmentSection", "HubSection", "AttitudeSection",
    "PlateSection", "PlySection", "ThermalSection", "CouplingSection", "SolverSection", "OutputSection", "build_section", "check_name",
    "check_string", "unknown_key_error", "FLUX_NAMES",
]


from ..constants import COUPLING_MODELS, EARTH_RADIUS, FLUX_NAMES
from ..errors import _UNSET, CaseError, _show  # noqa: F401  (CaseError is re-exported)


def unknown_key_error(key, value, label, allowed_names):
    """CaseError for a key that the section ``label`` (e.g. ``"[orbit]"``) does not have."""
    last = key.rsplit(".", 1)[-1]
    names = ", ".join(allowed_names)
    hint = difflib.get_close_matches(last, list(allowed_names), n=1)
    detail = f"unknown key (allowed keys in {label}: {names})"
    if hint:
        detail += f"; did you mean {hint[0]!r}?"
    return CaseError(key, value, "unknown key", names, detail=detail, show_value=False)


# --------------------------------------------------------------------------- checks
def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _to_float(v, key, allowed):
    if not _is_number(v):
        raise CaseError(key, v, "expected a number", allowed)
    try:
        x = float(v)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise CaseError(key, v, "not a finite number", allowed)
    return x


def _to_int(v, key, allowed):
    if not isinstance(v, int) or isinstance(v, bool):
        raise CaseError(key, v, "expected an integer", allowed)
    return int(v)


def _seq(v, key, n, what, allowed):
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise CaseError(key, v, f"expected a list of {n} {what}", allowed)
    return list(v)


def _checker(allowed):
    def wrap(fn):
        fn.allowed = allowed
        return fn
    return wrap


def number(allowed, ok=None):
    """A finite float (int accepted, bool refused) with ``ok(x)`` true."""
    @_checker(allowed)
    def check(v, key):
        x = _to_float(v, key, allowed)
        if ok is not None and not ok(x):
            raise CaseError(key, v, "out of range", allowed)
        return x
    return check


def fraction(unit="-"):
    return number(f"[0, 1] [{unit}]", lambda x: 0.0 <= x <= 1.0)


def _num(x):
    """1000 -> "1000", 1e5 -> "1e5", 0.001 -> "1e-3" (range bounds in messages)."""
    if x == 0 or 0.01 <= abs(x) < 1e4:
        return f"{x:g}"
    mant, exp = f"{x:e}".split("e")
    mant = mant.rstrip("0").rstrip(".")
    return f"{mant}e{int(exp)}"


def within(lo, hi, unit, open_lo=False):
    """A finite number in [lo, hi] (``open_lo``: (lo, hi]); the message names the range and unit."""
    left = "(" if open_lo else "["
    allowed = f"{left}{_num(lo)}, {_num(hi)}] [{unit}]"
    if open_lo:
        return number(allowed, lambda x: lo < x <= hi)
    return number(allowed, lambda x: lo <= x <= hi)


def int_within(lo, hi, unit=None):
    """An integer in lo..hi (bool refused)."""
    allowed = f"an integer in {lo}..{_num(hi)}" + (f" [{unit}]" if unit else "")
    return integer(allowed, lambda x: lo <= x <= hi)


#: Temperatures [K]: above 1 K (the sky is 2.7 K) and at most 5000 K (above any spacecraft material).
TEMPERATURE = within(1.0, 5000.0, "K")
#: Fluxes [W/m^2]: 1e5 is ~70 solar constants (the Sun at 0.12 AU).
FLUX = within(0.0, 1e5, "W/m^2")
#: Plate lengths and widths [m]: 1 mm to 1 km.
LENGTH = within(1e-3, 1e3, "m")
#: Conductivities [W/(m K)]: from aerogel-like insulation up to 1e9, far above diamond (~2e3), for
#: the k -> infinity limit studies of the tests.
CONDUCTIVITY = within(1e-6, 1e9, "W/(m K)")
#: Time steps [s]: 1 us to ~1 day; end times up to ~32 years (the cost guard, budget.py, bounds the steps).
STEP = within(1e-6, 1e5, "s")
END_TIME = within(0.0, 1e9, "s", open_lo=True)


def integer(allowed, ok):
    @_checker(allowed)
    def check(v, key):
        x = _to_int(v, key, allowed)
        if not ok(x):
            raise CaseError(key, v, "out of range", allowed)
        return x
    return check


@_checker("true or false")
def boolean(v, key):
    if not isinstance(v, bool):
        raise CaseError(key, v, "expected true or false", "true or false")
    return v


def check_string(v, key, allowed="a string"):
    if not isinstance(v, str):
        raise CaseError(key, v, "expected a string", allowed)
    try:
        v.encode("utf-8")
    except UnicodeEncodeError:
        raise CaseError(key, v, "not valid Unicode text", allowed) from None
    return v


def _quoted(options):
    return ", ".join(f'"{o}"' for o in options)


def choice(*options):
    allowed = "one of " + _quoted(options)

    @_checker(allowed)
    def check(v, key):
        check_string(v, key, allowed)
        if v not in options:
            raise CaseError(key, v, "not an allowed value", allowed)
        return v
    return check


NAME_MAX = 100
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]*\Z")


@_checker(f"one path component of 1..{NAME_MAX} characters: letters, digits, _ . + - "
          "(first a letter, digit or _; not ending in .)")
def check_name(v, key):
    """A case name: the folder ``thermoflex-out/<name>``, so one portable path component (no
    separator, not "." or "..", not dots-only, no leading "-" or "." and no trailing ".")."""
    check_string(v, key, check_name.allowed)
    if not v or len(v) > NAME_MAX or not _NAME.match(v) or v.endswith("."):
        raise CaseError(key, v, "not a usable name", check_name.allowed)
    return v


def safe_name(text, fallback="case"):
    """``text`` (e.g. a file stem) made into a name that :func:`check_name` accepts."""
    out = re.sub(r"[^A-Za-z0-9_.+-]+", "-", str(text)).strip("-.")[:NAME_MAX].rstrip("-.")
    if out and not _NAME.match(out):
        out = "_" + out[: NAME_MAX - 1]
    return out or fallback


def vector3(allowed, ok=None, what="number"):
    @_checker(allowed)
    def check(v, key):
        items = _seq(v, key, 3, "numbers", allowed)
        out = tuple(_to_float(x, key, allowed) for x in items)
        if ok is not None and not all(ok(x) for x in out):
            raise CaseError(key, v, f"each {what} out of range", allowed)
        return out
    return check


def _unit(v, key, n, tol, allowed, what="vector"):
    items = _seq(v, key, n, "numbers", allowed)
    x = tuple(_to_float(c, key, allowed) for c in items)
    norm = math.hypot(*x)
    if norm == 0.0:
        raise CaseError(key, v, f"zero {what}", allowed)
    if not math.isfinite(norm) or abs(norm - 1.0) > tol:
        raise CaseError(key, v, f"not a unit {what} (|v| = {norm:.10g})", allowed)
    return tuple(c / norm for c in x)


def unit_vector(unit="-"):
    allowed = f"3 numbers with |v| = 1 within 1e-4 [{unit}, hub axes]"

    @_checker(allowed)
    def check(v, key):
        return _unit(v, key, 3, 1e-4, allowed)
    return check


_ORIENT = '"nadir", "sun" or a quaternion [x, y, z, w] with |q| = 1 within 1e-6'


@_checker(_ORIENT)
def orientation(v, key):
    """"nadir", "sun" or a unit quaternion [x, y, z, w] (scalar last), stored normalised."""
    if isinstance(v, (list, tuple)):
        return _unit(v, key, 4, 1e-6, _ORIENT, "quaternion")
    if isinstance(v, str) and v in ("nadir", "sun"):
        return v
    raise CaseError(key, v, "not an attitude", _ORIENT)


@_checker('"orbital" or 3 numbers in [-100, 100] [rad/s, hub axes]')
def angular_velocity(v, key):
    if isinstance(v, (list, tuple)):
        return vector3(angular_velocity.allowed, lambda x: abs(x) <= 100.0, "component")(v, key)
    if isinstance(v, str) and v == "orbital":
        return v
    raise CaseError(key, v, "not an angular velocity", angular_velocity.allowed)


@_checker("the NAME of a [materials.NAME] section")
def material_name(v, key):
    return check_string(v, key, material_name.allowed)


@_checker("two integers [elements along the span, across], each in 1..4096")
def mesh(v, key):
    items = _seq(v, key, 2, "integers", mesh.allowed)
    out = tuple(_to_int(x, key, mesh.allowed) for x in items)
    if not all(1 <= x <= 4096 for x in out):
        raise CaseError(key, v, "out of range", mesh.allowed)
    return out


@_checker("a list of distinct names among " + _quoted(FLUX_NAMES) + " (may be empty)")
def flux_list(v, key):
    if not isinstance(v, (list, tuple)):
        raise CaseError(key, v, "expected a list of strings", flux_list.allowed)
    for item in v:
        if not isinstance(item, str) or item not in FLUX_NAMES:
            raise CaseError(key, v, f"unknown flux {_show(item)}", flux_list.allowed)
    if len(set(v)) != len(v):
        raise CaseError(key, v, "duplicate flux", flux_list.allowed)
    return tuple(v)


@_checker("3x3 symmetric positive-definite matrix whose principal moments lie in [1e-6, 1e14] "
          "and satisfy the triangle inequality [kg m^2]")
def inertia(v, key):
    allowed = inertia.allowed
    rows = _seq(v, key, 3, "rows of 3 numbers (3x3)", allowed)
    m = np.array([[_to_float(x, key, allowed) for x in _seq(r, key, 3, "rows of 3 numbers (3x3)",
                                                            allowed)] for r in rows])
    scale = float(np.max(np.abs(m)))
    if scale > 1e14:
        raise CaseError(key, v, "an entry over 1e14 kg m^2", allowed)
    if scale == 0.0:
        raise CaseError(key, v, "not positive definite (zero matrix)", allowed)
    a = m / scale
    if np.max(np.abs(a - a.T)) > 1e-9:
        raise CaseError(key, v, "not symmetric (within 1e-9 relative)", allowed)
    a = 0.5 * (a + a.T)
    lam = np.linalg.eigvalsh(a)
    if not np.all(lam > 1e-12):
        raise CaseError(key, v, f"not positive definite (principal moments "
                                f"{', '.join(f'{x * scale:.6g}' for x in lam)})", allowed)
    if lam[0] * scale < 1e-6:
        raise CaseError(key, v, f"a principal moment under 1e-6 kg m^2 ({lam[0] * scale:.6g})", allowed)
    if lam[2] > lam[0] + lam[1] + 1e-6 * lam[2]:
        raise CaseError(key, v, "principal moments break the triangle inequality "
                                f"({', '.join(f'{x * scale:.6g}' for x in lam)})", allowed)
    sym = 0.5 * (m + m.T)
    return tuple(tuple(float(x) for x in row) for row in sym)


_DEVICE = re.compile(r"cpu|cuda(:\d+)?\Z")


@_checker('"cpu", "cuda" or "cuda:N"')
def device(v, key):
    check_string(v, key, device.allowed)
    if not _DEVICE.match(v):
        raise CaseError(key, v, "not a device name", device.allowed)
    return v


# --------------------------------------------------------------------------- sections
REQUIRED = MISSING


def _f(default, check):
    if default is REQUIRED:
        return field(metadata={"check": check})
    return field(default=default, metadata={"check": check})


@dataclass(frozen=True, kw_only=True)
class OrbitSection:
    """[orbit]: circular orbit; angles in degrees."""
    altitude: float = _f(500e3, number(">= 100e3 and < 1e8 [m]", lambda x: 100e3 <= x < 1e8))
    beta_deg: float = _f(0.0, number("[-90, 90] [deg]", lambda x: -90.0 <= x <= 90.0))
    phase_deg: float = _f(0.0, within(-360.0, 360.0, "deg"))
    earth_radius: float = _f(EARTH_RADIUS, within(1e6, 1e8, "m"))
    shadow: str = _f("conical", choice("conical", "cylindrical"))


@dataclass(frozen=True, kw_only=True)
class EnvironmentSection:
    """[environment]: solar flux S, albedo factor A_E, Earth IR exitance J_E, the albedo model, self-shadowing."""
    solar_flux: float = _f(1361.0, FLUX)
    albedo: float = _f(0.30, fraction())
    earth_ir: float = _f(237.0, FLUX)
    fluxes: tuple = _f(FLUX_NAMES, flux_list)
    albedo_model: str = _f("cosine", choice("exact", "cosine"))
    #: the hub box and the plates shade the plates' sunlight (ray casting, docs/shading.md)
    self_shadowing: bool = _f(False, boolean)
    #: rays a point toward the visible Earth for the albedo / IR view that the hub and panels hide
    #: (self_shadowing on; 0: no Earth-view correction)
    earth_view_samples: int = _f(64, int_within(0, 4096, "rays a point"))


@dataclass(frozen=True, kw_only=True)
class HubSection:
    """[hub]: the rigid hub; inertia about its centre of mass in hub axes [kg m^2]."""
    mass: float = _f(500.0, within(1e-3, 1e12, "kg"))
    inertia: tuple = _f(((400.0, 0.0, 0.0), (0.0, 400.0, 0.0), (0.0, 0.0, 300.0)), inertia)
    size: tuple = _f((1.0, 1.0, 1.0), vector3("3 numbers in (0, 1000] [m]", lambda x: 0 < x <= 1e3, "size"))
    temperature: float = _f(293.15, TEMPERATURE)


@dataclass(frozen=True, kw_only=True)
class AttitudeSection:
    """[attitude]: mode, initial state, prescribed profile, controller gains."""
    mode: str = _f("free", choice("free", "prescribed", "controlled"))
    initial: object = _f("nadir", orientation)
    angular_velocity: object = _f("orbital", angular_velocity)
    profile: str = _f("inertial", choice("inertial", "orbital-rate", "spin-up"))
    spin_axis: tuple = _f((0.0, 1.0, 0.0), unit_vector())
    spin_rate: float = _f(0.0, within(-100.0, 100.0, "rad/s"))
    spin_time: float = _f(1.0, within(1e-3, 1e7, "s"))
    target: object = _f("nadir", orientation)
    kp: float = _f(0.0, within(0.0, 1e9, "N m/rad"))
    kd: float = _f(0.0, within(0.0, 1e9, "N m s/rad"))


MAX_PLIES = 100
_MATERIAL = "the NAME of a [materials.NAME] section or of a bundled material (docs/cases.md)"


@_checker(_MATERIAL)
def ply_material_name(v, key):
    return check_string(v, key, _MATERIAL)


@dataclass(frozen=True, kw_only=True)
class PlySection:
    """One ply of a ``[[plate]] layup`` (top, sun / cell side, first): the NAME of a material, its
    thickness and the angle of its axis 1 from the plate's span axis (x) toward y."""
    material: str = _f(REQUIRED, ply_material_name)
    thickness: float = _f(REQUIRED, within(1e-6, 1.0, "m"))
    angle_deg: float = _f(0.0, within(-90.0, 90.0, "deg"))


_LAYUP = (f"a list of 1..{MAX_PLIES} inline tables {{material = NAME, thickness = [m], angle_deg = [deg]}}, "
          "top (sun / cell side) first")


@_checker(_LAYUP)
def layup(v, key):
    """``[[plate]] layup`` -> a tuple of :class:`PlySection` (absent: the one-ply shortcut)."""
    if not isinstance(v, (list, tuple)):
        raise CaseError(key, v, "expected a list of plies", _LAYUP)
    if not 1 <= len(v) <= MAX_PLIES:
        raise CaseError(key, v, f"{len(v)} plies", _LAYUP)
    for k, ply in enumerate(v):
        if not isinstance(ply, dict):
            raise CaseError(key, v, f"ply {k} is not a table", _LAYUP)
    return tuple(build_section(PlySection, ply, f"{key}.{k}", "layup ply") for k, ply in enumerate(v))


@dataclass(frozen=True, kw_only=True)
class PlateSection:
    """[[plate]]: one thin rectangular panel clamped at its root edge (plate axes P:
    x along ``span_axis``, z along ``normal_axis`` (the top face), y = z x x).  Its section is
    ``layup`` (plies top first; ``thickness``, if given, their sum) or, without one, the
    one-ply shortcut ``material`` + ``thickness``.  The stored ``thickness`` is the stack's h
    in both cases."""
    length: float = _f(REQUIRED, LENGTH)
    width: float = _f(REQUIRED, LENGTH)
    thickness: float = _f(None, within(1e-6, 1.0, "m"))      # required without a layup (_cross_check)
    root: tuple = _f((0.5, 0.0, 0.0), vector3("3 numbers in [-1000, 1000] [m, hub axes]",
                                              lambda x: abs(x) <= 1e3))
    span_axis: tuple = _f((1.0, 0.0, 0.0), unit_vector())
    normal_axis: tuple = _f((0.0, 0.0, 1.0), unit_vector())
    mesh: tuple = _f((8, 4), mesh)
    material: str = _f(None, material_name)                  # required without a layup, absent with one
    layup: tuple | None = _f(None, layup)
    top_absorptivity: float = _f(0.80, fraction())
    top_emissivity: float = _f(0.85, fraction())
    bottom_absorptivity: float = _f(0.30, fraction())
    bottom_emissivity: float = _f(0.80, fraction())
    electrical_efficiency: float = _f(0.0, number("[0, 1) [-]", lambda x: 0.0 <= x < 1.0))
    cell_face: str = _f("top", choice("top", "bottom"))
    root_conductance: float = _f(0.0, within(0.0, 1e6, "W/(m K)"))
    root_inplane: str = _f("determinate", choice("determinate", "sliding", "clamped"))

    def _cross_check(self, path):
        self = self._resolve_section(path)
        limit = min(self.length, self.width)
        if not self.thickness < limit:
            raise CaseError(f"{path}.thickness", self.thickness, "out of range",
                            f"> 0 and < min(length, width) = {limit:g} [m]",
                            detail=f"out of range, not thinner than min(length, width) = "
                                   f"{limit:g}, allowed: > 0 and < {limit:g} [m]")
        dot = sum(a * b for a, b in zip(self.span_axis, self.normal_axis))
        if abs(dot) > 1e-6:
            raise CaseError(f"{path}.normal_axis", list(self.normal_axis),
                            f"not perpendicular to span_axis (n . s = {dot:.3g})",
                            "a unit vector with |n . span_axis| <= 1e-6")
        return self

    def _resolve_section(self, path):
        if self.layup is None:
            for name, check in (("thickness", within(1e-6, 1.0, "m")), ("material", material_name)):
                if getattr(self, name) is None:
                    raise CaseError(f"{path}.{name}", reason="missing required key (without a layup)",
                                    allowed=check.allowed)
            return self
        if self.material is not None:
            raise CaseError(f"{path}.material", self.material, "not allowed with a layup",
                            "absent when layup is given (each ply names its material)",
                            detail="not allowed with a layup: each ply names its material (remove "
                                   f"{path}.material, or remove {path}.layup for the one-ply shortcut)")
        h = math.fsum(p.thickness for p in self.layup)
        if self.thickness is not None and abs(self.thickness - h) > 1e-9 * h:
            raise CaseError(f"{path}.thickness", self.thickness, "not the sum of the layup's ply thicknesses",
                            f"the plies' sum {h:.12g} [m] (within 1e-9 relative), or absent",
                            detail=f"not the sum of the layup's ply thicknesses ({h:.12g} m), allowed: "
                                   f"{h:.12g} [m] within 1e-9 relative, or leave it out")
        if not 1e-6 <= h <= 1.0:
            raise CaseError(f"{path}.layup", [p.thickness for p in self.layup], "out of range",
                            "ply thicknesses summing to [1e-6, 1] [m]",
                            detail=f"the plies sum to {h:.6g} m, allowed: [1e-6, 1] [m]", show_value=False)
        return replace(self, thickness=h)


@dataclass(frozen=True, kw_only=True)
class ThermalSection:
    """[thermal]: uniform initial temperature T0 (T1 starts at 0); the through-thickness model
    ("linear": T0, T1 per node; "layered": ``layers_per_ply`` sub-layers per ply, the interface
    temperatures per node: laminate.Section.thermal_model)."""
    initial_temperature: float = _f(290.0, TEMPERATURE)
    through_thickness: str = _f("linear", choice("linear", "layered"))
    layers_per_ply: int = _f(2, int_within(1, 50))


@dataclass(frozen=True, kw_only=True)
class CouplingSection:
    """[coupling]: which normal and attitude the heating sees."""
    model: str = _f("full", choice(*COUPLING_MODELS))


@dataclass(frozen=True, kw_only=True)
class SolverSection:
    """[solver]: time step, end time, generalised-alpha rho_inf, Newton settings."""
    dt: float = _f(0.05, STEP)
    t_end: float = _f(600.0, END_TIME)
    thermal_dt: float | None = _f(None, STEP)
    thermal_t_end: float | None = _f(None, END_TIME)
    rho_inf: float = _f(0.6, fraction())
    tolerance: float = _f(1e-8, number("[1e-16, 1) [-]", lambda x: 1e-16 <= x < 1.0))
    max_iterations: int = _f(30, int_within(1, 1000))
    device: str = _f("cpu", device)
    linear_solver: str = _f("direct", choice("direct", "krylov"))
    allow_large: bool = _f(False, boolean)     # run past the cost guard (config/budget.py)


@dataclass(frozen=True, kw_only=True)
class OutputSection:
    """[output]: record every N steps, nodal fields, checkpoint every N steps (0: none)."""
    every: int = _f(1, int_within(1, 1e9, "steps"))
    fields: bool = _f(False, boolean)
    checkpoint_every: int = _f(0, int_within(0, 1e9, "steps, 0 = none"))


def build_section(cls, table, path, label):
    """Validate one TOML table ``table`` at dotted ``path`` into an instance of ``cls``."""
    if not isinstance(table, dict):
        raise CaseError(path, table, "expected a table", f"a {label} table")
    names = [f.name for f in fields(cls)]
    for k in table:
        if k not in names:
            raise unknown_key_error(f"{path}.{k}", table[k], label, names)
    values = {}
    for f in fields(cls):
        key = f"{path}.{f.name}"
        check = f.metadata["check"]
        if f.name in table:
            values[f.name] = check(table[f.name], key)
        elif f.default is MISSING:
            raise CaseError(key, reason="missing required key",
                            allowed=getattr(check, "allowed", ""))
    obj = cls(**values)
    post = getattr(obj, "_cross_check", None)
    return post(path) if post is not None else obj
