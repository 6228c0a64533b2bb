"""Validated cases: TOML loading, dotted-key overrides, serialisation (DESIGN.md section 1).

A :class:`Case` is built from the TOML data of a case file (``raw``), validated as a whole:
every section becomes a frozen dataclass (:mod:`thermoflex_warp.config.schema` holds the
fields, defaults, units and checks).  A value the product refuses raises
:class:`CaseError` naming the dotted key, the value and the allowed range.

    >>> case = load_case("leo-solar-array")
    >>> thin = case.override({"plate.0.thickness": 0.001, "solver.t_end": 60.0})

Imports nothing of the project but its own schema and TOML helpers, ``laminate`` (the plates'
sections), ``errors`` and ``constants``.
"""
from __future__ import annotations

import copy
import math
import os
import types
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources

from ..constants import DEFAULT_CASE
from ..laminate import Ply, Section
from .materials import LIBRARY_NAME, MaterialSection, build_material, bundled_materials, material_table_name
from .schema import (
    FLUX_NAMES, AttitudeSection, CaseError, CouplingSection, EnvironmentSection,
    HubSection, OrbitSection, OutputSection, PlateSection, PlySection, SolverSection,
    ThermalSection, build_section, check_name, check_string, safe_name,
)
from .dynamics import DampingSection, LoadSection, StructureSection, check_dynamics
from .wings import build_wings, plate_key
from .wings import layout as wing_layout
from .toml_text import DOTTED_KEY, dumps, parse_param, parse_set, parse_value, tomllib

__all__ = [
    "Case", "CaseError", "load_case", "list_cases", "parse_set", "parse_param", "parse_value",
    "case_to_toml", "first_clamped_frequency_estimate", "time_step_limit", "check_time_step",
    "OrbitSection", "EnvironmentSection", "HubSection", "AttitudeSection", "PlateSection",
    "MaterialSection", "PlySection", "ThermalSection", "CouplingSection", "StructureSection", "DampingSection",
    "LoadSection", "SolverSection", "OutputSection", "SECTIONS", "TOP_LEVEL_KEYS", "FLUX_NAMES",
    "DEFAULT_CASE",
]

_CASES_PACKAGE = "thermoflex_warp.cases"

#: The plain sections ([name] -> dataclass), in the order they are validated.
SECTIONS = {
    "orbit": OrbitSection, "environment": EnvironmentSection, "hub": HubSection,
    "attitude": AttitudeSection, "thermal": ThermalSection, "coupling": CouplingSection,
    "structure": StructureSection, "damping": DampingSection, "solver": SolverSection,
    "output": OutputSection,
}
TOP_LEVEL_KEYS = ("name", "description", *SECTIONS, "plate", "wing", "load", "materials")


@dataclass(frozen=True)
class Case:
    """A validated case.  Sections are frozen dataclasses; ``plates`` is a tuple of
    :class:`PlateSection` (TOML ``[[plate]]``); ``loads`` one of :class:`LoadSection` per
    ``[[load]]`` (none by default); ``materials`` a read-only mapping NAME ->
    :class:`MaterialSection` of the case's own ``[materials.NAME]`` and of the bundled library's
    materials that its plates name (``thermoflex_warp/cases/materials.toml``; a case's own NAME
    replaces the bundled one).  ``raw`` is the case as plain TOML data (overrides applied, defaults
    not filled), a fresh deep copy on each access.  ``source`` (a path or
    ``"bundled:<name>"``) does not take part in equality."""

    name: str
    description: str
    orbit: OrbitSection
    environment: EnvironmentSection
    hub: HubSection
    attitude: AttitudeSection
    thermal: ThermalSection
    coupling: CouplingSection
    structure: StructureSection
    damping: DampingSection
    solver: SolverSection
    output: OutputSection
    plates: tuple
    materials: Mapping = field(hash=False)
    loads: tuple = ()
    #: one WingSection per [[wing]] (config/wings.py); their panels are in ``plates`` after the [[plate]]s
    wings: tuple = ()
    source: str = field(default="<dict>", compare=False)
    _raw: dict = field(default_factory=dict, compare=False, repr=False)
    _sections: tuple = field(default=(), compare=False, repr=False)

    # -- construction ----------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Mapping, source: str = "<dict>", name: str = "case") -> "Case":
        """Validate plain case data (as read from TOML); ``name`` is the default of the
        top-level ``name`` key (load_case passes the file stem, made a usable name)."""
        return _validate(_plain(data, "case"), source, name)

    # -- access ------------------------------------------------------------------------
    @property
    def raw(self) -> dict:
        return copy.deepcopy(self._raw)

    def to_dict(self) -> dict:
        """The case as plain TOML data (a deep copy of ``raw``)."""
        return copy.deepcopy(self._raw)

    def layout(self) -> tuple:
        """Every wing of the structure (config/wings.WingLayout): each [[plate]] a one-panel wing
        clamped to the hub, then the [[wing]]s."""
        return wing_layout(self)

    def plate_key(self, i: int) -> str:
        """The dotted key of ``plates[i]``: ``plate.i`` or, for a wing's panel, ``wing.w.panel.k``."""
        return plate_key(self, i)

    def material_of(self, plate_index: int) -> MaterialSection:
        """The plate's material: that of the one-ply shortcut, or for a ``layup`` plate the top
        (sun / cell side) ply's material; :meth:`section_of` gives the whole stack."""
        plate = self.plates[plate_index]
        name = plate.material if plate.layup is None else plate.layup[0].material
        return self.materials[name]

    def section_of(self, plate_index: int) -> Section:
        """The plate's :class:`thermoflex_warp.laminate.Section` (plies top first, each ply's
        material named): the one-ply section of ``material`` and ``thickness``, or the
        ``layup``.  Built once, when the case is validated."""
        if len(self._sections) == len(self.plates):
            return self._sections[plate_index]
        return _section(self.plates[plate_index], self.materials, self.plate_key(plate_index))

    def stack_of(self, plate_index: int):
        """The plate's through-thickness thermal model (laminate.StackThermal) for ``[thermal]
        through_thickness`` and ``layers_per_ply``."""
        return self.section_of(plate_index).thermal_model(self.thermal.through_thickness,
                                                          int(self.thermal.layers_per_ply))

    # -- overrides ---------------------------------------------------------------------
    def override(self, changes: Mapping[str, object]) -> "Case":
        """A new case with dotted keys set (``"plate.0.thickness"``, ``"solver.t_end"``,
        ``"environment.fluxes"``; list items by index), validated again as a whole.  A value
        of None removes the key (back to its default).  The original is unchanged."""
        if not isinstance(changes, Mapping):
            raise TypeError("override() takes a mapping of dotted keys to values")
        data = self.to_dict()
        for key, value in changes.items():
            _apply(data, key, value)
        return _validate(data, self.source, self.name)


# --------------------------------------------------------------------------- validation
def _plain(value, key):
    """Deep copy of ``value`` as plain TOML data (tuples -> lists, numpy -> Python)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v, f"{key}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{key}.{i}") for i, v in enumerate(value)]
    if isinstance(value, (str, bool, int, float)) or value is None:
        return value
    tolist = getattr(value, "tolist", None)  # numpy scalars and arrays
    if callable(tolist):
        return _plain(tolist(), key)
    return value  # refused by the checks with the key's allowed range


def _validate(raw: dict, source: str, default_name: str) -> Case:
    if not isinstance(raw, dict):
        raise CaseError("case", raw, "expected a table of sections")
    for k in raw:
        if k not in TOP_LEVEL_KEYS:
            raise CaseError(k, raw[k], "unknown section", ", ".join(TOP_LEVEL_KEYS),
                            detail="unknown section or top-level key (allowed: "
                                   + ", ".join(TOP_LEVEL_KEYS) + ")", show_value=False)
    name = check_name(raw.get("name", default_name), "name")
    description = check_string(raw.get("description", ""), "description")
    sections = {k: build_section(cls, raw.get(k, {}), k, f"[{k}]") for k, cls in SECTIONS.items()}

    materials_raw = raw.get("materials", {})
    if not isinstance(materials_raw, dict):
        raise CaseError("materials", materials_raw, "expected a table of [materials.NAME] tables")
    materials = {}
    for mname, table in materials_raw.items():
        materials[material_table_name(mname)] = build_material(table, f"materials.{mname}")
    library = bundled_materials()

    if "plate" not in raw and "wing" not in raw:
        raise CaseError("plate", reason="missing required section",
                        allowed="one or more [[plate]] or [[wing]] tables")
    plates_raw = raw.get("plate", [])
    if not isinstance(plates_raw, list):
        raise CaseError("plate", plates_raw, "expected an array of tables",
                        "one or more [[plate]] tables")
    if not plates_raw and "wing" not in raw:
        raise CaseError("plate", plates_raw, "no plate", "one or more [[plate]] or [[wing]] tables")

    def build_plate(table, path):
        plate = build_section(PlateSection, table, path, "[[plate]]")
        named = ([(f"{path}.material", plate.material)] if plate.layup is None else
                 [(f"{path}.layup.{k}.material", p.material) for k, p in enumerate(plate.layup)])
        for key, mname in named:
            if mname not in materials:
                if mname not in library:
                    defined = ", ".join(sorted(materials)) or "none"
                    raise CaseError(key, mname, "no such material",
                                    f"defined: {defined}; bundled: {', '.join(sorted(library))}",
                                    detail=f"no [materials.{mname}] section (defined: {defined}) and no "
                                           f"bundled material of that name (bundled: {', '.join(sorted(library))})")
                materials[mname] = library[mname]
        if plate.layup is None and materials[plate.material].type != "isotropic":
            raise CaseError(f"{path}.material", plate.material,
                            f"a {materials[plate.material].type} material without a layup",
                            "an isotropic material, or a layup",
                            detail=f"a {materials[plate.material].type} material: the one-ply shortcut "
                                   "(material + thickness) takes an isotropic one; give "
                                   f'layup = [{{material = "{plate.material}", thickness = ...}}] instead')
        return plate

    plates, sections_of = [], []
    for i, table in enumerate(plates_raw):
        plate = build_plate(table, f"plate.{i}")
        plates.append(plate)
        sections_of.append(_section(plate, materials, f"plate.{i}"))
    wings, panels = build_wings(raw.get("wing", []), len(plates), build_plate)
    for plate, path in panels:
        plates.append(plate)
        sections_of.append(_section(plate, materials, path))

    loads_raw = raw.get("load", [])
    if not isinstance(loads_raw, list):
        raise CaseError("load", loads_raw, "expected an array of tables", "[[load]] tables (or none)")
    loads = tuple(build_section(LoadSection, t, f"load.{k}", "[[load]]") for k, t in enumerate(loads_raw))
    check_dynamics(sections["structure"], loads, plates,
                   n_wings=len(plates) - sum(len(w.panels) for w in wings) + len(wings))
    return Case(name=name, description=description, **sections, plates=tuple(plates), loads=loads, wings=tuple(wings),
                materials=types.MappingProxyType(materials), source=source,
                _raw=copy.deepcopy(raw), _sections=tuple(sections_of))


def _section(plate: PlateSection, materials, path) -> Section:
    """The laminate Section of ``plate`` (materials: NAME -> MaterialSection); CaseError naming
    ``plate.i.layup`` for a stack that laminate refuses (plies of different reference
    temperatures) or that has no in-plane stiffness (honeycomb only)."""
    if plate.layup is None:
        plies = [Ply(materials[plate.material].ply_material(plate.material), plate.thickness, 0.0)]
        key = f"{path}.material"
    else:
        plies = [Ply(materials[p.material].ply_material(p.material), p.thickness, p.angle_deg) for p in plate.layup]
        key = f"{path}.layup"
    value = [p.material.name for p in plies]
    try:
        section = Section(plies)
    except ValueError as exc:
        raise CaseError(key, value, str(exc), "plies of one reference_temperature",
                        detail=f"{exc} (plies {', '.join(value)}); allowed: plies whose materials have "
                               "one reference_temperature [K]", show_value=False) from None
    if not (section.bending_stiffness > 0.0 and section.A[0, 0] > 0.0):
        raise CaseError(key, value, "no in-plane stiffness", "at least one ply that is not a honeycomb core",
                        detail="no in-plane or bending stiffness: a layup needs at least one ply that is "
                               f"not a honeycomb core (plies {', '.join(value)})", show_value=False)
    return section


def _apply(data: dict, key, value) -> None:
    """Set dotted ``key`` in ``data`` in place (None deletes)."""
    if not isinstance(key, str) or not DOTTED_KEY.match(key.strip()):
        raise CaseError(str(key), reason="not a dotted key", allowed="e.g. plate.0.thickness")
    key = key.strip()
    parts = key.split(".")
    if parts[0] not in TOP_LEVEL_KEYS:
        raise CaseError(key, value, "unknown section", ", ".join(TOP_LEVEL_KEYS),
                        detail=f"unknown section {parts[0]!r} (allowed: "
                               + ", ".join(TOP_LEVEL_KEYS) + ")", show_value=False)
    node = data
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        here = ".".join(parts[:depth + 1])
        if isinstance(node, dict):
            if last:
                if value is None:
                    node.pop(part, None)
                else:
                    node[part] = _plain(value, key)
                return
            node = node.setdefault(part, {})
        elif isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise CaseError(key, value, f"no item {part!r} in {here.rsplit('.', 1)[0]} "
                                f"(it has {len(node)})",
                                f"an index 0..{len(node) - 1}" if node else "no index (empty)",
                                show_value=False)
            idx = int(part)
            if last:
                if value is None:
                    del node[idx]
                else:
                    node[idx] = _plain(value, key)
                return
            node = node[idx]
        else:
            parent = ".".join(parts[:depth])
            raise CaseError(key, value, f"{parent} is a value, not a table or list",
                            show_value=False)


# --------------------------------------------------------------------------- loading
def _bundled(name: str):
    return resources.files(_CASES_PACKAGE).joinpath(f"{name}.toml")


def _read(path_or_resource, label: str) -> dict:
    try:
        with path_or_resource.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError("case", label, "not valid TOML", detail=f"not valid TOML: {exc}") \
            from None
    except UnicodeDecodeError as exc:
        raise CaseError("case", label, "not UTF-8 text", detail=f"not UTF-8 text: {exc}") \
            from None


def load_case(name_or_path) -> Case:
    """Load a bundled case by name (``thermoflex_warp/cases/<name>.toml``) or a TOML file by
    path, and validate it.  A Case passes through unchanged."""
    if isinstance(name_or_path, Case):
        return name_or_path
    try:
        text = os.fspath(name_or_path)
    except TypeError:
        raise CaseError("case", name_or_path, "expected a case name or a path") from None
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    looks_like_path = (isinstance(name_or_path, os.PathLike) or text.endswith(".toml")
                       or "/" in text or os.sep in text)
    if not looks_like_path and DOTTED_KEY.match(text) and "." not in text and text != LIBRARY_NAME:
        res = _bundled(text)
        if res.is_file():
            return _validate(_read(res, text), f"bundled:{text}", text)
    if not os.path.isfile(text):
        names = ", ".join(n for n, _ in list_cases()) or "none"
        raise CaseError("case", text, "no bundled case or file of that name",
                        f"a bundled case ({names}) or a path to a .toml file")
    from pathlib import Path
    path = Path(text)
    return _validate(_read(path, text), os.path.abspath(text), safe_name(path.stem))


def list_cases() -> list[tuple[str, str]]:
    """(name, description) of the bundled cases, sorted by name (the material library
    ``materials.toml`` is not a case)."""
    out = []
    for res in resources.files(_CASES_PACKAGE).iterdir():
        if not res.name.endswith(".toml") or not res.is_file():
            continue
        name = res.name[: -len(".toml")]
        if name == LIBRARY_NAME:
            continue
        try:
            description = str(_read(res, name).get("description", ""))
        except CaseError as exc:
            description = f"(unreadable: {exc})"
        out.append((name, description))
    return sorted(out)


def case_to_toml(case) -> str:
    """TOML text of ``case.raw`` (with ``name`` written out), such that
    ``load_case(path_of(case_to_toml(c))) == c``.  Accepts a Case or plain case data."""
    data = case.to_dict() if isinstance(case, Case) else _plain(case, "case")
    if isinstance(case, Case) and "name" not in data:
        data = {"name": case.name, **data}
    return dumps(data)


# --------------------------------------------------------------------------- time step
_BETA1 = 1.8751040687  # first root of cos(b) cosh(b) = -1 (clamped-free beam)


def first_clamped_frequency_estimate(plate: PlateSection, section) -> float:
    """First bending frequency [Hz] of the plate as an Euler-Bernoulli cantilever of length
    L: omega1 = 1.8751040687^2 sqrt(D / m) / L^2 with D the section's spanwise bending
    stiffness (``Section.bending_stiffness``) and m its areal mass.  ``section`` is a
    laminate.Section (``Case.section_of(i)``) or an isotropic MaterialSection (then the
    one-ply section of ``plate.thickness``: D = E h^3 / (12 (1 - nu^2)), m = rho h)."""
    if isinstance(section, MaterialSection):
        section = Section([Ply(section.ply_material(), plate.thickness, 0.0)])
    omega = _BETA1 ** 2 * math.sqrt(section.bending_stiffness / section.areal_mass) / plate.length ** 2
    return omega / (2.0 * math.pi)


def _mode_plate(case: Case, i: int):
    """The plate whose cantilever estimate bounds plate i's first mode: itself, or for a wing's panel
    the whole wing as one latched cantilever of that panel's section (hinges and the other panels
    only lower the wing's first frequency; a panel alone is no cantilever)."""
    for wing in case.wings:
        if i in wing.panels:
            from dataclasses import replace
            return replace(case.plates[i], length=sum(case.plates[p].length for p in wing.panels))
    return case.plates[i]


def time_step_limit(case: Case) -> tuple[float, int]:
    """(largest structural dt [s] = 1/20 of the shortest first clamped-mode period, index
    of the plate that sets it)."""
    periods = [1.0 / first_clamped_frequency_estimate(_mode_plate(case, i), case.section_of(i))
               for i in range(len(case.plates))]
    i = min(range(len(periods)), key=periods.__getitem__)
    return periods[i] / 20.0, i


def check_time_step(case: Case, dt: float | None = None) -> None:
    """Refuse (CaseError at ``solver.dt``) a structural step over a twentieth of the
    shortest first clamped-mode period.  Thermal-only runs (rigid structure) skip it."""
    dt = case.solver.dt if dt is None else float(dt)
    limit, i = time_step_limit(case)
    if not dt <= limit:
        f1 = first_clamped_frequency_estimate(_mode_plate(case, i), case.section_of(i))
        raise CaseError(
            "solver.dt", dt, "over a twentieth of the first clamped-mode period",
            f"<= {limit:.4g} [s]",
            detail=(f"over a twentieth of the first clamped-mode period of "
                    f"{f'plate {i}' if case.plate_key(i).startswith('plate') else case.plate_key(i) + ' (its wing as one latched cantilever)'} "
                    f"(f1 ~ {f1:.4g} Hz, period {1.0 / f1:.4g} s), allowed: <= {limit:.4g} [s] "
                    "(use solver.thermal_dt for thermal-only runs)"))
