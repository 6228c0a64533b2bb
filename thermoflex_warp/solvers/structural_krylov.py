"""Multigrid-preconditioned Krylov solves of the full structure on the Warp device (issue 18 item 2):
``[solver] linear_solver = "krylov"`` (docs/multigrid.md, "Wired into the simulation").

The structure's three kinds of solve, all with matrices of the plates' free dofs:

- the initial equilibrium ``(K + Kg_T) q0 = f_T`` (Model.initial_state) and the consistent initial
  accelerations with ``M_ff`` (StructuralStepper._solve_accelerations): SPD, so PCG with a V-cycle on
  the matrix itself;
- the step's tangent ``J_ff = (1 - am) M + (1 - af)(g h (D + G(w)) + b h^2 (K + K_cf(w) + Kg))``: its
  symmetric part ``J_s = (J + J^T) / 2`` is positive definite and its skew part is the Coriolis
  ``(1 - af) g h G(w)``; right-preconditioned GMRES(30) on ``J_ff`` with the V-cycle on ``J_s``
  (PCG with the V-cycle on ``J_ff`` where ``J_ff`` is symmetric, e.g. at w = 0).

Each matrix is block-diagonal over the plates (no term couples two plates' elastic dofs), so each
plate is solved on its own with its own hierarchy (fe/multigrid.Multigrid: the grid ladder and the
prolongations, built once per Structure; the Galerkin coarse operators, block inverses and
lambda_max rebuilt for each matrix).  A plate's free-dof block goes into its full nodal 6 x 6 BSR
layout by the identity trick (fe/multigrid.py).  The matrices and the Krylov vectors live on the
device across the Newton iterations and steps (as long as the stepper keeps its tangent); per solve
the right-hand side goes to the device and the solution back (the Newton's update, convergence test
and the 6-row rigid border stay on the host, StructuralStepper._factor).

Falls back to the direct solves (with the reason in :func:`select`'s second value, also kept as
``StructuralStepper.krylov_reason``) for the reduced model, for a hinged wing (several panels sharing
dofs at the hinges), for a plate whose mesh has no coarser grid (the ladder stops at
``COARSEST_NODES`` nodes; odd counts coarsen on non-nested grids, ``ODD``), and for a support the hierarchy's rule does
not describe.  The solves stop at a relative residual ``rtol = min(1e-10, 1e-2 tol)`` (tol the
Newton's), so the Newton converges to the same tolerance as with SuperLU.
"""
import copy
import functools
import time
import weakref

import numpy as np
import scipy.sparse as sp
import warp as wp

from ..fe import device_matrices as ko
from ..fe import multigrid as mg
#: the structural hierarchy's coarsest grid and odd-count rule (fe/device_matrices.py, where the
#: structure's membrane solves take them too)
from ..fe.device_matrices import COARSEST_NODES, ODD

#: relative residual of the one-off SPD solves (initial equilibrium and accelerations): the initial
#: accelerations are M^-1 of the equilibrium's residual, so that residual is taken to round-off
STATIC_RTOL = 1e-13
#: GMRES restart length, and the iteration cap of one solve
RESTART = 30
MAXITER = 600

_BACKENDS = weakref.WeakKeyDictionary()          # Structure -> (KrylovStructure or None, reason)


def ineligible(structure) -> str | None:
    """Why the multigrid-Krylov backend does not apply to ``structure``, or None where it does."""
    if structure.n_modes > 0:
        return "the reduced model (structure.modes > 0) has dense modal matrices: direct solves"
    for i, b in enumerate(structure.bodies):
        if getattr(b, "n_panels", 1) > 1 or not hasattr(b.fe, "mesh"):
            return f"body {i} is a hinged wing (panels sharing hinge dofs): not in this increment, direct solves"
        why = ko.plate_ineligible(b.fe)
        if why is not None:
            return f"body {i}: {why}: direct solves"
    return None


def select(structure):
    """(the structure's KrylovStructure, None) where ``[solver] linear_solver = "krylov"`` and the
    backend applies; (None, reason) where krylov was asked for and does not apply; (None, None) for
    "direct".  One backend per Structure (its hierarchies are built once)."""
    if structure.case.solver.linear_solver != "krylov":
        return None, None
    if structure not in _BACKENDS:
        reason = ineligible(structure)
        _BACKENDS[structure] = (None, reason) if reason else (KrylovStructure(structure), None)
    return _BACKENDS[structure]


class PlateBlock:
    """One plate's place in the free-dof vector ([lo, hi)), its free dofs among its full ones and its
    multigrid hierarchy (grids and prolongations; operators set per matrix)."""

    def __init__(self, fe, lo, hi, device):
        self.fe = fe
        self.lo, self.hi, self.device = int(lo), int(hi), device
        self.free = np.asarray(fe.free)
        self.n_nodes = fe.mesh.n_nodes
        self.fixed = np.flatnonzero(mg.fixed_mask(fe.mesh, fe.root_inplane).ravel())
        self.hierarchy = mg.plate_hierarchy(fe, COARSEST_NODES, ODD)

    @property
    def ops(self) -> "ko.PlateOperators":
        """The plate's Ms and K on the device (fe/device_matrices.py), assembled on first use."""
        if getattr(self, "_ops", None) is None:
            self._ops = ko.PlateOperators(self.fe, mg.fixed_mask(self.fe.mesh, self.fe.root_inplane))
        return self._ops

    def embed(self, A: sp.spmatrix) -> sp.csr_matrix:
        """The plate's free-dof block ``A`` in the full 6 x 6 nodal layout: 1 on the fixed diagonal."""
        C = sp.coo_matrix(A)
        n = 6 * self.n_nodes
        rows = np.concatenate([self.free[C.row], self.fixed])
        cols = np.concatenate([self.free[C.col], self.fixed])
        vals = np.concatenate([C.data, np.ones(self.fixed.size)])
        return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))

    @functools.cached_property
    def _map(self):
        return ko.FreeMap(self.free, self.n_nodes, self.device)

    def to_device(self, b):
        return self._map.to_nodal(b)

    def from_device(self, x):
        return self._map.from_nodal(x)


class KrylovStructure:
    """The multigrid-Krylov backend of one Structure on its device: ``spd(A)`` and ``tangent(J)`` give
    objects with SuperLU's ``.solve(b)`` (one vector or columns).  ``log``: (kind, plate, iterations,
    relative residual) of every solve since the last :meth:`reset_log`."""

    def __init__(self, structure):
        self.device = structure.device
        self.rtol = min(1e-10, 1e-2 * float(structure.case.solver.tolerance))
        offs = structure.offsets
        with wp.ScopedDevice(self.device):
            self.plates = [PlateBlock(b.fe, offs[i], offs[i + 1], self.device) for i, b in enumerate(structure.bodies)]
        self.nf = int(offs[-1])
        self.log = []
        #: operator setups (one per spd / tangent call), and the wall seconds in setups and in solves
        self.setups, self.setup_s, self.solve_s = 0, 0.0, 0.0

    @property
    def levels(self) -> int:
        return max(len(p.hierarchy.meshes) for p in self.plates)

    def reset_log(self):
        self.log = []
        self.setup_s = self.solve_s = 0.0

    def spd(self, A, rtol=STATIC_RTOL) -> "KrylovSolve":
        """PCG with the V-cycle on A (symmetric positive definite), e.g. M_ff, K_ff + Kg (one-off
        solves: to ``rtol``)."""
        return KrylovSolve(self, A, "cg", rtol)

    def tangent(self, J) -> "KrylovSolve":
        """The step's tangent: GMRES with the V-cycle on its symmetric part, or PCG where J is symmetric."""
        J = sp.csr_matrix(J)
        skew = abs(J - J.T)
        symmetric = skew.nnz == 0 or skew.max() <= 1e-14 * abs(J).max()
        return KrylovSolve(self, J, "cg" if symmetric else "gmres", self.rtol)

    # -------------------------------------------------------------- matrices formed on the device
    def mass(self, rtol=STATIC_RTOL) -> "KrylovSolve":
        """PCG on M_ff = Ms o SAME, formed on the device (fe/device_matrices.py)."""
        return KrylovSolve(self, None, "cg", rtol, parts=lambda k, p: (p.ops.combine(ko.SAME, 0.0),) * 2)

    def stiffness(self, Kg=None, rtol=STATIC_RTOL) -> "KrylovSolve":
        """PCG on K_ff + Kg (Kg a resultant_kg.ResultantKg or None), formed on the device."""
        zero = np.zeros((6, 6))

        def parts(k, p):
            A = p.ops.combine(zero, 1.0, None if Kg is None else Kg.bsr(k), 1.0)
            return A, A
        return KrylovSolve(self, None, "cg", rtol, parts=parts)

    def tangent_parts(self, axes, w, Kg, cM, cC, cK, rayleigh) -> "KrylovSolve":
        """The step's tangent ``cM M + cC (D + G(w)) + cK (K + K_cf(w) + Kg)`` (D = a_R M + b_R K,
        ``rayleigh`` = (a_R, b_R); Kg a ResultantKg or None; ``axes`` the plates' axes C now) formed on
        the device, each plate's symmetric part (without G) for its V-cycle: GMRES, or PCG where G
        vanishes (w = 0)."""
        coef = [ko.tangent_coefficients(C, w, cM, cC, cK, rayleigh) for C in axes]
        symmetric = all(not np.any(c[1]) for c in coef)

        def parts(k, p):
            sym, skw, ck, ckg = coef[k]
            kg = None if Kg is None else Kg.bsr(k)
            S = p.ops.combine(sym, ck, kg, ckg)
            return (S, S) if symmetric else (p.ops.combine(sym + skw, ck, kg, ckg), S)
        return KrylovSolve(self, None, "cg" if symmetric else "gmres", self.rtol, parts=parts)

    def blocks(self, A):
        """The plates' diagonal blocks of A; raises if A couples two plates."""
        A = sp.csr_matrix(A)
        if A.shape != (self.nf, self.nf):
            raise ValueError(f"structural matrix {A.shape}, the free dofs are {self.nf}")
        out = [A[p.lo:p.hi, p.lo:p.hi] for p in self.plates]
        if len(out) > 1 and sum(abs(B).sum() for B in out) < abs(A).sum() * (1.0 - 1e-15):
            raise ValueError("the structural matrix couples two plates: not block-diagonal")
        return out


class KrylovSolve:
    """One matrix's device operators and preconditioners (one per plate), with ``solve(b)``."""

    def __init__(self, backend: KrylovStructure, A, method, rtol, parts=None):
        """``A`` the host free-dof matrix, or None with ``parts(k, plate) -> (A_k, S_k)``: plate k's
        constrained device BSR operator and the one its V-cycle is built on (fe/device_matrices.py)."""
        self.backend, self.method, self.rtol = backend, method, float(rtol)
        self.ops = []
        t0 = time.perf_counter()
        with wp.ScopedDevice(backend.device):
            if parts is not None:
                for k, p in enumerate(backend.plates):
                    Ad, Sd = parts(k, p)
                    self.ops.append((p, Ad, copy.copy(p.hierarchy).set_operator(Sd)))
            for p, B in zip(backend.plates, () if parts is not None else backend.blocks(A)):
                full = p.embed(B)
                Ad = mg.to_bsr(full, backend.device)
                if method == "cg":
                    S, Sd = full, Ad
                else:
                    S = (0.5 * (full + full.T)).tocsr()
                    Sd = mg.to_bsr(S, backend.device)
                prec = copy.copy(p.hierarchy).set_operator(Sd, host=S)
                self.ops.append((p, Ad, prec))
            wp.synchronize_device(backend.device)
        backend.setups += 1
        backend.setup_s += time.perf_counter() - t0

    def solve(self, b):
        b = np.asarray(b, dtype=float)
        if b.ndim == 2:
            return np.column_stack([self.solve(np.ascontiguousarray(c)) for c in b.T])
        be = self.backend
        x = np.zeros_like(b)
        t0 = time.perf_counter()
        with wp.ScopedDevice(be.device):
            for k, (p, Ad, prec) in enumerate(self.ops):
                bd = p.to_device(b[p.lo:p.hi])
                xd = wp.zeros_like(bd)
                if self.method == "cg":
                    its, res = mg.pcg(Ad, bd, xd, prec, self.rtol, MAXITER)
                else:
                    its, res = mg.gmres(Ad, bd, xd, prec, self.rtol, RESTART, MAXITER)
                be.log.append((self.method, k, its, res))
                x[p.lo:p.hi] = p.from_device(xd)
        be.solve_s += time.perf_counter() - t0
        return x
