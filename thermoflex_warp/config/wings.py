"""``[[wing]]`` and ``[[wing.panel]]``: hinged multi-panel arrays (docs/wings.md).

A wing is a chain of rectangular panels along its span axis, inboard first, joined by hinges;
its root (the drive's interface on the hub) is ``root``, a rigid massless yoke of
``yoke_length`` leads from it to the first panel's inboard edge.  Each panel takes the keys of a
``[[plate]]`` but ``root``, ``span_axis`` and ``normal_axis`` (the wing's), plus the joint at its
inboard edge: ``hinge_stiffness`` [N m/rad] and ``hinge_damping`` [N m s/rad] of a line hinge,
both omitted for a latched (rigid) joint.

The validated case keeps every panel as a :class:`PlateSection` in ``case.plates`` (after the
``[[plate]]`` entries, wing by wing, inboard first), so that the heating, the thermal model and
the meshes treat a panel as they treat a plate; ``case.wings`` holds one :class:`WingSection`
per ``[[wing]]`` with the panels' plate indices and joints.  ``case.layout()`` lists every wing
of the structure, a ``[[plate]]`` as a one-panel wing clamped to the hub without a drive.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from .schema import (
    REQUIRED, CaseError, PlateSection, _f, build_section, choice, unit_vector, vector3, within,
)

DRIVES = ("fixed", "prescribed", "sun-tracking")
#: drives the dynamics implements today (the others are refused with a clear message)
IMPLEMENTED_DRIVES = DRIVES
#: keys a panel takes from the wing, not from its own table
WING_GEOMETRY = ("root", "span_axis", "normal_axis")


def _times_check(v, key):
    allowed = "a list of 2..1000 increasing times [s] from 0"
    if not isinstance(v, (list, tuple)) or not 2 <= len(v) <= 1000:
        raise CaseError(key, v, "expected a list of 2..1000 times", allowed)
    out = tuple(within(0.0, 1e9, "s")(x, key) for x in v)
    if out[0] != 0.0 or any(b <= a for a, b in zip(out, out[1:])):
        raise CaseError(key, v, "not increasing from 0", allowed)
    return out


_times_check.allowed = "a list of 2..1000 increasing times [s] from 0"


def _angles_check(v, key):
    allowed = "a list of angles in [-1e6, 1e6] [deg], one a time"
    if not isinstance(v, (list, tuple)) or not 2 <= len(v) <= 1000:
        raise CaseError(key, v, "expected a list of 2..1000 angles", allowed)
    return tuple(within(-1e6, 1e6, "deg")(x, key) for x in v)


_angles_check.allowed = "a list of angles in [-1e6, 1e6] [deg], one a time"


def _optional(check):
    def wrapped(v, key):
        return None if v is None else check(v, key)
    wrapped.allowed = getattr(check, "allowed", "")
    return wrapped


@dataclass(frozen=True, kw_only=True)
class JointSection:
    """The joint at a panel's inboard edge: a line hinge (rotational spring and damper about the
    edge, spread evenly over the width) or, with both keys omitted, a latched rigid joint."""
    hinge_stiffness: float | None = _f(None, _optional(within(1e-9, 1e12, "N m/rad", open_lo=True)))
    hinge_damping: float | None = _f(None, _optional(within(0.0, 1e12, "N m s/rad")))

    @property
    def latched(self) -> bool:
        return self.hinge_stiffness is None

    def _cross_check(self, path):
        if self.hinge_stiffness is None and self.hinge_damping is not None:
            raise CaseError(f"{path}.hinge_damping", self.hinge_damping, "a hinge damper without a hinge spring",
                            "with hinge_stiffness > 0 [N m/rad] (a free hinge is a mechanism), or both omitted "
                            "for a latched joint")
        return self


@dataclass(frozen=True, kw_only=True)
class WingSection:
    """[[wing]]: a chain of hinged panels on a solar-array drive.  ``panels``: the plate indices of
    its panels in ``case.plates`` (inboard first); ``joints``: their inboard joints."""
    root: tuple = _f((0.5, 0.0, 0.0), vector3("3 numbers in [-1000, 1000] [m, hub axes]", lambda x: abs(x) <= 1e3))
    span_axis: tuple = _f((1.0, 0.0, 0.0), unit_vector())
    normal_axis: tuple = _f((0.0, 0.0, 1.0), unit_vector())
    drive: str = _f("fixed", choice(*DRIVES))
    #: [deg] the drive angle at t = 0 (a fixed drive's always; the panels' normal turned about the span
    #: axis; with drive_angles_deg, its first angle instead)
    drive_angle_deg: float = _f(0.0, within(-360.0, 360.0, "deg"))
    yoke_length: float = _f(0.0, within(0.0, 1000.0, "m"))
    #: [rad/s] the prescribed drive's rate, reached from rest over ``drive_spin_up``
    drive_rate: float = _f(0.0, within(-10.0, 10.0, "rad/s"))
    #: [s] the prescribed drive's smooth start: the rate rises as (1 - cos(pi t / T)) / 2 (0: at once)
    drive_spin_up: float = _f(0.0, within(0.0, 1e7, "s"))
    #: [s] a prescribed drive's angle profile instead of a rate: times (increasing, from 0) ...
    drive_times: tuple | None = _f(None, _optional(_times_check))
    #: [deg] ... and the drive angles there (a C2 cubic spline through them, at rest at both ends)
    drive_angles_deg: tuple | None = _f(None, _optional(_angles_check))
    kp: float = _f(0.0, within(0.0, 1e9, "N m/rad"))
    kd: float = _f(0.0, within(0.0, 1e9, "N m s/rad"))
    rate_limit: float = _f(0.01, within(1e-9, 10.0, "rad/s", open_lo=True))
    drive_inertia: float = _f(0.0, within(0.0, 1e9, "kg m^2"))
    panels: tuple = _f((), None)        # set from the [[wing.panel]] tables, not a key
    joints: tuple = _f((), None)

    def _cross_check(self, path):
        dot = sum(a * b for a, b in zip(self.span_axis, self.normal_axis))
        if abs(dot) > 1e-6:
            raise CaseError(f"{path}.normal_axis", list(self.normal_axis),
                            f"not perpendicular to span_axis (n . s = {dot:.3g})",
                            "a unit vector with |n . span_axis| <= 1e-6")
        if (self.drive_times is None) != (self.drive_angles_deg is None):
            key = "drive_angles_deg" if self.drive_angles_deg is None else "drive_times"
            raise CaseError(f"{path}.{key}", None, "missing: an angle profile needs both drive_times and drive_angles_deg",
                            "as many angles [deg] as times [s]")
        if self.drive_times is not None:
            if len(self.drive_times) != len(self.drive_angles_deg):
                raise CaseError(f"{path}.drive_angles_deg", list(self.drive_angles_deg),
                                f"{len(self.drive_angles_deg)} angles for {len(self.drive_times)} times",
                                "one angle [deg] a time")
            if self.drive != "prescribed" or self.drive_rate != 0.0:
                raise CaseError(f"{path}.drive_times", list(self.drive_times), "an angle profile needs "
                                'drive = "prescribed" and no drive_rate', 'drive = "prescribed", drive_rate = 0')
        if self.drive == "sun-tracking" and not self.kp > 0.0:
            raise CaseError(f"{path}.kp", self.kp, "a sun-tracking drive without a proportional gain",
                            "> 0 [N m/rad] (with kd [N m s/rad] and drive_inertia [kg m^2])")
        if self.drive not in IMPLEMENTED_DRIVES:
            raise CaseError(f"{path}.drive", self.drive, "not implemented yet in this version (issue 17: the sun-"
                            "tracking drive's servo)", " | ".join(f'"{d}"' for d in IMPLEMENTED_DRIVES))
        return self

    def axes(self):
        """(span, normal) unit vectors [hub axes] of the panels: the normal turned by the fixed drive
        angle about the span axis (right hand)."""
        s = self.span_axis
        n = self.normal_axis
        a = math.radians(self.drive_angle_deg if self.drive_angles_deg is None else self.drive_angles_deg[0])
        sxn = (s[1] * n[2] - s[2] * n[1], s[2] * n[0] - s[0] * n[2], s[0] * n[1] - s[1] * n[0])
        n_rot = tuple(math.cos(a) * n[i] + math.sin(a) * sxn[i] for i in range(3))
        return s, n_rot


@dataclass(frozen=True)
class WingLayout:
    """One wing of the structure: its plates (indices into ``case.plates``, inboard first), their
    inboard joints (JointSection), the root [m, hub axes], the yoke length [m]; ``section``: the
    [[wing]] it comes from (None for a [[plate]], a one-panel wing clamped to the hub)."""
    plates: tuple
    joints: tuple
    root: tuple
    yoke_length: float = 0.0
    section: WingSection | None = None
    key: str = "plate.0"

    @property
    def n_panels(self) -> int:
        return len(self.plates)

    @property
    def simple(self) -> bool:
        """A single panel clamped at its root: the plate model of today, unchanged."""
        return self.n_panels == 1 and self.joints[0].latched


def build_wings(wings_raw, first_plate: int, build_plate):
    """([WingSection], [(plate, path)] of the panels) of the ``wing`` array of tables;
    ``build_plate(table, path)`` validates one panel's plate keys (the caller's material checks)."""
    if not isinstance(wings_raw, list):
        raise CaseError("wing", wings_raw, "expected an array of tables", "[[wing]] tables (or none)")
    wings, plates = [], []
    index = first_plate
    for w, table in enumerate(wings_raw):
        path = f"wing.{w}"
        if not isinstance(table, dict):
            raise CaseError(path, table, "expected a table", "a [[wing]] table")
        table = dict(table)
        panels_raw = table.pop("panel", None)
        for k in ("panels", "joints"):
            if k in table:
                raise CaseError(f"{path}.{k}", table[k], "unknown key", "the [[wing.panel]] tables give the panels")
        table.pop("panels", None)
        wing = build_section(WingSection, table, path, "[[wing]]")
        if not isinstance(panels_raw, list) or not panels_raw:
            raise CaseError(f"{path}.panel", panels_raw, "no panel", "one or more [[wing.panel]] tables, inboard first")
        span, normal = wing.axes()
        x = wing.yoke_length
        joints, idx, width, ny = [], [], None, None
        for k, ptable in enumerate(panels_raw):
            ppath = f"{path}.panel.{k}"
            if not isinstance(ptable, dict):
                raise CaseError(ppath, ptable, "expected a table", "a [[wing.panel]] table")
            ptable = dict(ptable)
            for g in WING_GEOMETRY:
                if g in ptable:
                    raise CaseError(f"{ppath}.{g}", ptable[g], "set by the wing",
                                    f"absent: the panels of a wing take {path}.{g} (and the chain's lengths)")
            joint = build_section(JointSection, {j: ptable.pop(j) for j in ("hinge_stiffness", "hinge_damping")
                                                 if j in ptable}, ppath, "[[wing.panel]]")
            if k > 0:
                for key, default in (("root_inplane", None), ("root_conductance", 0.0)):
                    if key in ptable and ptable[key] != default and (key != "root_conductance" or ptable[key]):
                        raise CaseError(f"{ppath}.{key}", ptable[key], "only the inboard panel has a root",
                                        f"absent on panels 1.. (the joint between panels is the hinge: "
                                        f"{ppath}.hinge_stiffness)")
            root = tuple(wing.root[i] + x * span[i] for i in range(3))
            ptable.update(root=list(root), span_axis=list(span), normal_axis=list(normal))
            plate = build_plate(ptable, ppath)
            if width is None:
                width, ny = plate.width, plate.mesh[1]
            elif abs(plate.width - width) > 1e-9 * width:
                raise CaseError(f"{ppath}.width", plate.width, "not the width of the wing's panel 0",
                                f"{width:g} [m] (hinged panels share their edges node by node)")
            elif plate.mesh[1] != ny:
                raise CaseError(f"{ppath}.mesh", list(plate.mesh), "not the elements across of panel 0",
                                f"[any, {ny}] (hinged panels share their edges node by node)")
            plates.append((plate, ppath))
            joints.append(joint)
            idx.append(index)
            index += 1
            x += plate.length
        wings.append(replace(wing, panels=tuple(idx), joints=tuple(joints)))
    return wings, plates


def layout(case) -> tuple:
    """Every wing of the structure (WingLayout): the [[plate]]s first, each a one-panel wing, then
    the [[wing]]s."""
    out = []
    n_wing_panels = sum(len(w.panels) for w in case.wings)
    latched = JointSection()
    for i in range(len(case.plates) - n_wing_panels):
        out.append(WingLayout((i,), (latched,), tuple(case.plates[i].root), 0.0, None, f"plate.{i}"))
    for w, wing in enumerate(case.wings):
        out.append(WingLayout(tuple(wing.panels), tuple(wing.joints), tuple(wing.root), float(wing.yoke_length),
                              wing, f"wing.{w}"))
    return tuple(out)


def plate_key(case, i) -> str:
    """The dotted key of plate i of ``case.plates``: ``plate.i`` or ``wing.w.panel.k``."""
    n_plain = len(case.plates) - sum(len(w.panels) for w in case.wings)
    if i < n_plain:
        return f"plate.{i}"
    for w, wing in enumerate(case.wings):
        if i in wing.panels:
            return f"wing.{w}.panel.{wing.panels.index(i)}"
    raise IndexError(i)


PANEL_KEYS = tuple(f.name for f in fields(PlateSection) if f.name not in WING_GEOMETRY)
__all__ = ["WingSection", "JointSection", "WingLayout", "build_wings", "layout", "plate_key", "DRIVES", "REQUIRED"]
