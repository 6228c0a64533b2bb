"""What a run will cost, estimated from the case before anything is built (the cost guard).

    b = estimate(case, "coupled", t_end=120.0)      # steps, records, dofs, memory
    check_budget(b)                                  # CaseError (exit 2) over a limit

A pure function of the case, the run kind, the end time and the start time: no mesh, no
matrix is built.  The counts are those of ``fe/mesh.py``'s numbering: per plate with an
``nx`` x ``ny`` mesh, ``nf (nx+1)(ny+1)`` thermal dofs (:func:`thermal_fields`: nf = 2, T0 and
T1 per node, with ``[thermal] through_thickness = "linear"``; the layered model's interface
temperatures otherwise) and ``6 (nx+1)(ny+1)``
structural dofs less the clamped root (w, w_x, w_y, w_xy, u along the root and v at its
midpoint, or along it); the pattern nonzeros are those of bilinear elements
(``(3 nx + 1)(3 ny + 1)`` node pairs, times nf^2 or 36).  The memory estimate is

    BASE_BYTES + STRUCTURAL_BYTES_PER_DOF * structural dofs + THERMAL_BYTES_PER_DOF * thermal dofs
               + records * (RECORD_BYTES + RECORD_BYTES_PER_PLATE * plates
                            + FIELD_BYTES_PER_VALUE * nodal values per record with [output] fields)

calibrated on measured peak resident memory (``ru_maxrss``) of runs on this project's 2-core
CPU machine: coupled 32x16 / 64x32 / 128x64 meshes (3.3k / 12.7k / 50k structural dofs) took
72 / 300 / 1200 MB above the ~250 MB of the imported libraries, 22-24 kB per structural dof
(the stiffness, mass, prestress and coupling operators on their patterns, the sparse LU
factor); thermal-only 128x64 / 256x128 took 3.5-4.6 kB per thermal dof; a record took
~2 kB (one plate), a field value ~3 x its 8 bytes (the record list, the stacked array and the
file).  Reduced models (``structure.modes > 0``) build the full plate operators for their
modes, so they count as full.  The factors round up; the estimate is within a factor ~1.5 for
these meshes and is meant to refuse runs that cannot fit, not to size a machine exactly.
The full model with ``[solver] linear_solver = "krylov"`` on plates clamped to the hub (no
[[wing]]: a hinged wing falls back to the direct solves) holds no factor: its host memory is the
operators on their patterns and the Newton's dense (3, 3, nf) work arrays, ``KRYLOV_BYTES_PER_DOF``
a structural dof (measured: 5.59 GB peak at 580x290, 1.01e6 structural and 3.4e5 thermal dofs, on
the GPU machine's host, 2026-12-22: 3.6 kB a structural dof above the base and thermal terms; the
factor takes 6 kB).

Limits: ``MAX_STEPS`` steps, ``MAX_RECORDS`` records, and the memory estimate against the
memory available now (``/proc/meminfo`` MemAvailable, else ``os.sysconf`` available pages,
else ``FALLBACK_MEMORY``).  ``[solver] allow_large = true`` (``--set solver.allow_large=true``)
lifts the guard on purpose.  Imports nothing of the project but ``errors`` and config.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

from ..constants import RUN_KINDS
from ..errors import CaseError
from .schema import END_TIME

__all__ = ["Budget", "estimate", "check_budget", "check_end_time", "available_memory",
           "run_dt", "default_t_end", "thermal_fields", "MAX_STEPS", "MAX_RECORDS"]

MAX_STEPS = 10_000_000
MAX_RECORDS = 1_000_000
BASE_BYTES = 300 * 2 ** 20
STRUCTURAL_BYTES_PER_DOF = 24 * 1024
KRYLOV_BYTES_PER_DOF = 6 * 1024
THERMAL_BYTES_PER_DOF = 5 * 1024
RECORD_BYTES = 2 * 1024
RECORD_BYTES_PER_PLATE = 1024
FIELD_BYTES_PER_VALUE = 24
FALLBACK_MEMORY = 8 * 2 ** 30
_OVERRIDE = "set solver.allow_large = true (--set solver.allow_large=true) to run it anyway"


def _gib(n):
    g = n / 2 ** 30
    return f"{g:,.0f} GiB" if g >= 100 else (f"{g:.3g} GiB" if g >= 1 else f"{n / 2 ** 20:.3g} MiB")


def available_memory() -> int:
    """[bytes] memory available to a new run now: MemAvailable of /proc/meminfo, else the
    available physical pages (os.sysconf), else FALLBACK_MEMORY (8 GiB)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return FALLBACK_MEMORY


def run_dt(case, kind) -> float:
    """[s] the step of a run of ``kind`` (solver.thermal_dt in thermal-only runs where given)."""
    sol = case.solver
    return float(sol.thermal_dt or sol.dt) if kind == "thermal-only" else float(sol.dt)


def default_t_end(case, kind) -> float:
    """[s] the end time of a run of ``kind`` without --t-end."""
    sol = case.solver
    return float(sol.thermal_t_end or sol.t_end) if kind == "thermal-only" else float(sol.t_end)


def _keys(kind):
    """(step key, end-time key) of a run kind, as messages name them."""
    if kind == "thermal-only":
        return "solver.thermal_dt (or solver.dt)", "solver.thermal_t_end (or solver.t_end) / --t-end"
    return "solver.dt", "solver.t_end / --t-end"


def check_end_time(t_end, t_now=0.0, kind="coupled") -> float:
    """``t_end`` [s] as a float, refused (CaseError at solver.t_end) unless finite, in the range
    of solver.t_end, and later than the current time ``t_now``."""
    key = "solver.thermal_t_end" if kind == "thermal-only" else "solver.t_end"
    what = ("solver.thermal_t_end (or solver.t_end)" if kind == "thermal-only" else key) \
        + " / --t-end / run(t_end=...)"
    if isinstance(t_end, bool) or not isinstance(t_end, (int, float)):
        try:
            t_end = float(t_end)
        except (TypeError, ValueError):
            raise CaseError(key, t_end, "expected a number", END_TIME.allowed,
                            detail=f"expected a number ({what}), allowed: {END_TIME.allowed}") from None
    try:
        x = END_TIME(t_end, key)
    except CaseError as exc:
        raise CaseError(key, t_end, exc.reason, exc.allowed,
                        detail=f"{exc.reason} ({what}), allowed: {exc.allowed}") from None
    if not x > t_now:
        raise CaseError(key, x, f"> {t_now:g} s (the current time)",
                        detail=f"not after the current time ({what}), allowed: > {t_now:g} [s]")
    return x


@dataclass(frozen=True)
class Budget:
    """What a run will cost (``steps``/``records`` None: the end time is not known yet)."""
    case: object
    kind: str
    dt: float
    t0: float
    t_end: float | None
    steps: int | None
    records: int | None
    thermal_dofs: int
    structural_dofs: int
    nonzeros: int
    model_bytes: int
    record_bytes: int
    available_bytes: int

    @property
    def memory_bytes(self) -> int:
        return self.model_bytes + self.record_bytes

    def summary(self) -> str:
        """One line for ``thermoflex check``."""
        head = (f"{self.steps:,} steps of {self.dt:g} s to t = {self.t_end:g} s, {self.records:,} records, "
                if self.steps is not None else "")
        return (f"{self.kind}: {head}{self.thermal_dofs:,} thermal + {self.structural_dofs:,} structural dofs "
                f"({self.nonzeros:,} pattern nonzeros), memory ~{_gib(self.memory_bytes)} "
                f"(available {_gib(self.available_bytes)})")


def _plate_counts(plate):
    nx, ny = plate.mesh
    nodes = (nx + 1) * (ny + 1)
    pairs = (3 * nx + 1) * (3 * ny + 1)
    inplane = {"clamped": 2 * (ny + 1), "sliding": ny + 2, "determinate": 3}[plate.root_inplane]
    clamped = 4 * (ny + 1) + inplane
    return nodes, nx * ny, pairs, 6 * nodes - clamped


def thermal_fields(case, plate_index) -> int:
    """nf, the thermal fields per node of plate ``plate_index``: 2 (T0, T1) for ``[thermal]
    through_thickness = "linear"``, else the layered model's interface temperatures of its
    section (``layers_per_ply`` sub-layers per ply: 1 + plies * layers_per_ply)."""
    th = case.thermal
    if th.through_thickness == "linear":
        return 2
    # = case.section_of(i).thermal_model("layered", layers_per_ply).nf (tests/test_layup_inputs.py
    # checks it), counted without building the model's matrices: the guard runs before anything
    # is built, and 100 plies x 50 sub-layers would take minutes to integrate
    return 1 + len(case.section_of(plate_index).plies) * int(th.layers_per_ply)


def estimate(case, kind="coupled", t_end=None, t0=0.0, available=None) -> Budget:
    """The cost of a run of ``kind`` of ``case`` from ``t0`` to ``t_end`` [s] (None: the model
    only, no steps or records)."""
    if kind not in RUN_KINDS:
        raise CaseError("run kind", kind, "invalid value", ", ".join(RUN_KINDS))
    thermal = kind != "mechanical-only"
    structural = kind != "thermal-only"
    nT = nS = nnz = field_values = 0
    for i, plate in enumerate(case.plates):
        nodes, elements, pairs, free = _plate_counts(plate)
        if thermal:
            nf = thermal_fields(case, i)
            nT += nf * nodes
            nnz += nf * nf * pairs
            field_values += nf * nodes + 6 * elements
            if getattr(case.environment, "self_shadowing", False):
                field_values += 10 * elements       # sunlit shares (2 an element) and points (2 x 2 x 2)
        if structural:
            nS += free
            nnz += 36 * pairs
            field_values += 3 * nodes
    dt = run_dt(case, kind)
    steps = records = None
    rec_bytes = 0
    if t_end is not None:
        steps = max(math.ceil((float(t_end) - float(t0)) / dt - 1e-9), 1)
        records = math.floor(float(t_end) / (dt * case.output.every)) + 2
        per = RECORD_BYTES + RECORD_BYTES_PER_PLATE * len(case.plates)
        if case.output.fields:
            per += FIELD_BYTES_PER_VALUE * field_values
        rec_bytes = records * per
    device_path = (case.solver.linear_solver == "krylov" and int(case.structure.modes) == 0
                   and all(lay.simple for lay in case.layout()))
    model = (BASE_BYTES + (KRYLOV_BYTES_PER_DOF if device_path else STRUCTURAL_BYTES_PER_DOF) * nS
             + THERMAL_BYTES_PER_DOF * nT)
    return Budget(case, kind, dt, float(t0), None if t_end is None else float(t_end), steps, records,
                  nT, nS, nnz, model, rec_bytes, available_memory() if available is None else int(available))


def check_budget(b: Budget) -> Budget:
    """Refuse (CaseError, exit status 2) a run over MAX_STEPS steps, MAX_RECORDS records or the
    available memory, naming the keys that set the cost; ``[solver] allow_large = true`` lifts it."""
    if b.case.solver.allow_large:
        return b
    dt_key, end_key = _keys(b.kind)
    if b.steps is not None and b.steps > MAX_STEPS:
        raise CaseError(
            end_key.split(" ")[0], b.t_end, "too many steps", f"<= {MAX_STEPS:,} steps",
            detail=(f"the {b.kind} run would take {b.steps:,} steps of {dt_key} = {b.dt:g} s from "
                    f"t = {b.t0:g} s to {end_key} = {b.t_end:g} s, allowed: <= {MAX_STEPS:,} steps; "
                    f"shorten the run, lengthen the step, or {_OVERRIDE}"))
    if b.records is not None and b.records > MAX_RECORDS:
        raise CaseError(
            "output.every", b.case.output.every, "too many records", f"<= {MAX_RECORDS:,} records",
            detail=(f"the {b.kind} run would record {b.records:,} times (every {b.case.output.every} "
                    f"step(s) of {dt_key} = {b.dt:g} s to {end_key} = {b.t_end:g} s), allowed: <= "
                    f"{MAX_RECORDS:,} records; raise output.every, or {_OVERRIDE}"))
    if b.memory_bytes > b.available_bytes:
        sizes = [(_plate_counts(p)[0], i) for i, p in enumerate(b.case.plates)]
        i = max(sizes)[1]
        mesh = list(b.case.plates[i].mesh)
        parts = (f"{b.thermal_dofs:,} thermal + {b.structural_dofs:,} structural dofs ~{_gib(b.model_bytes)}"
                 + (f", {b.records} records ~{_gib(b.record_bytes)}" if b.records else ""))
        raise CaseError(
            f"plate.{i}.mesh", mesh, "too large for this machine's memory",
            f"an estimate <= {_gib(b.available_bytes)} available",
            detail=(f"the {b.kind} run would need ~{_gib(b.memory_bytes)} ({parts}) and "
                    f"{_gib(b.available_bytes)} is available; coarsen plate.N.mesh, record less "
                    f"(output.every, output.fields), or {_OVERRIDE}"))
    return b
