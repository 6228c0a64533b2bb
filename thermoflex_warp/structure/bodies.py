"""Floating-frame inertia of one flexible plate: the shape integrals (invariants) in plate axes.

A plate point sits, in hub axes, at ``u_bar = r_root + C (x0 + N q)`` with x0 = (x, y, 0)
its undeformed position in plate axes P, C = C_BP, N the 3 x nf shape matrix of the free
dofs (u, v from the membrane, w from the BFS element) and q the elastic coordinates.
With rho_P = C^T r_root + x0 + N q the position in plate axes, every inertia term of the
floating-frame equations (Shabana, Dynamics of Multibody Systems, ch. 5) follows from

    S_ij = int rho N_i^T N_j            (nf x nf, sparse, i, j in {x, y, z})
    B_ij(q) = int rho N_i^T rho_P,j = B0_ij + S_ij q      (nf vectors)
    m, s0 = int rho x0, J0 = int rho x0 x0^T               (rigid, undeformed)

e.g. the centrifugal force ``sum_ij W_ij B_ij`` with W = skew(w_P)^2, the Coriolis force
``2 sum_ij skew(w_P)_ij S_ij q'``, the rotation-elastic coupling
``(int rho skew(rho_P) N)_a = sum_bc eps_abc B_cb`` and the second moment
``int rho rho_P rho_P^T``.  All are exact for the discretised plate (consistent mass).
"""
import functools

import numpy as np
import scipy.sparse as sp

from ..rotations import skew, skew_square
from ..timing import timed


class FlexiblePlate:
    """Invariants of one plate restricted to its free (unclamped) dofs."""

    #: the plate's device products of Ms and K (device_products.PlateProducts), where the structure's
    #: solves are the device ones; None: the host SciPy products below
    products = None

    def __init__(self, fe, length: float, width: float):
        self.fe = fe
        self.C = np.asarray(fe.C_BP, dtype=float)
        self.root = np.asarray(fe.root, dtype=float)
        self.rP = self.C.T @ self.root
        f = fe.free
        self.nf = f.size
        dirs = fe.direction[f]
        mom = fe.moments[:, f]
        self.Sbar = np.stack([mom[0] * (dirs == i) for i in range(3)])      # int rho N_i
        xm = np.stack([mom[1] * (dirs == i) for i in range(3)])             # int rho x N_i
        ym = np.stack([mom[2] * (dirs == i) for i in range(3)])             # int rho y N_i
        self.B0 = np.zeros((3, 3, self.nf))
        for i in range(3):
            for j in range(3):
                self.B0[i, j] = self.Sbar[i] * self.rP[j]
            self.B0[i, 0] += xm[i]
            self.B0[i, 1] += ym[i]
        self.M = fe.reduce(fe.M).tocsr()
        self.K = fe.reduce(fe.K).tocsr()
        L, W = float(length), float(width)
        self.mass = fe.mass
        self.s0 = self.mass * np.array([0.5 * L, 0.0, 0.0])
        self.J0 = self.mass * np.diag([L * L / 3.0, W * W / 12.0, 0.0])
        rP = self.rP
        self.J00 = self.mass * np.outer(rP, rP) + np.outer(rP, self.s0) + np.outer(self.s0, rP) + self.J0

    @functools.cached_property
    def S(self):
        """S_ij = int rho N_i^T N_j (free dofs, 3 x 3 nested list of CSR): the scalar mass's direction
        blocks mask_i Ms mask_j, built on first use (the device path's products take Ms itself,
        device_products.py)."""
        fe = self.fe
        dirs = fe.direction[fe.free]
        Ms = fe.reduce(fe.Ms).tocsr()
        masks = [sp.diags((dirs == i).astype(float)) for i in range(3)]
        S = [[(masks[i] @ Ms @ masks[j]).tocsr() for j in range(3)] for i in range(3)]
        for row in S:
            for m in row:
                m.eliminate_zeros()
        return S

    @functools.cached_property
    def S_stack(self):
        """The nine S_ij on their union pattern (fe/assembly.PatternStack), for sum_ij c_ij S_ij."""
        from ..fe.assembly import PatternStack
        return PatternStack([self.S[i][j] for i in range(3) for j in range(3)])

    # ------------------------------------------------------------------ invariants at q
    def B(self, q):
        """B_ij(q), shape (3, 3, nf)."""
        if self.products is not None:                # S_ij q = mask_i P_j(q), three device products; the
            return self.products.B(q, self.rP)       # compact rows (device_products.DirectionalB)
        out = self.B0.copy()
        for i in range(3):                 # S_ij q block by block (no stacked copy of the nine S_ij)
            for j in range(3):
                if self.S[i][j].nnz:
                    out[i, j] += self.S[i][j] @ q
        return out

    def first_moment(self, q):
        """int rho u_bar [kg m], hub axes."""
        return self.mass * self.root + self.C @ (self.s0 + self.Sbar @ q)

    def second_moment_P(self, q, B=None):
        """int rho rho_P rho_P^T [kg m^2], plate axes."""
        B = self.B(q) if B is None else B
        if _compact(B):
            return self.J00 + B.second_moment(q)
        # (9, nf) matrix-vector products (BLAS) rather than einsum over (3, 3, nf): 1e6-dof plates
        P = (self.B0.reshape(9, -1) @ q).reshape(3, 3).T    # P_ij = int rho rho0_i (N q)_j = q . B0_ji
        Q = ((B - self.B0).reshape(9, -1) @ q).reshape(3, 3)  # Q_ij = q^T S_ij q
        return self.J00 + P + P.T + Q

    def inertia(self, q, B=None):
        """Inertia about the hub origin [kg m^2], hub axes."""
        J = self.second_moment_P(q, B)
        return self.C @ (np.trace(J) * np.eye(3) - J) @ self.C.T

    def rotation_coupling(self, B):
        """int rho skew(u_bar) N_bar, shape (3, nf), hub axes (the M_wf block)."""
        if _compact(B):
            return B.curl(self.C)
        MP = np.stack([B[2, 1] - B[1, 2], B[0, 2] - B[2, 0], B[1, 0] - B[0, 1]])     # sum_bc eps_abc B_cb
        return self.C @ MP

    def translation_coupling(self):
        """int rho N_bar, shape (3, nf), hub axes (the M_Rf block, times A)."""
        return self.C @ self.Sbar

    def centrifugal(self, omega, B):
        """int rho N_bar^T w x (w x u_bar), shape (nf,) [N]."""
        wP = self.C.T @ omega
        W = skew_square(wP)
        if _compact(B):
            return B.weighted(W)
        return W.ravel() @ B.reshape(9, -1)                # sum_ij W_ij B_ij

    def coriolis(self, omega, qd):
        """2 int rho N_bar^T w x (N_bar q'), shape (nf,) [N]."""
        wt = skew(self.C.T @ omega)
        if self.products is not None:                # sum_i mask_i sum_j 2 wt_ij P_j(q')
            return self.products.weighted(qd, 2.0 * wt)
        out = np.zeros(self.nf)
        for i in range(3):
            for j in range(3):
                if wt[i, j] != 0.0 and self.S[i][j].nnz:
                    out += 2.0 * wt[i, j] * (self.S[i][j] @ qd)
        return out

    def coriolis_matrix(self, omega):
        """d(coriolis)/dq' (sparse nf x nf, skew-symmetric)."""
        return self.S_stack.combine(2.0 * skew(self.C.T @ omega).ravel())

    def gyroscopic_moment(self, omega, qd, B):
        """2 int rho u_bar x (w x N_bar q') [N m], hub axes."""
        wP = self.C.T @ omega
        G = B.moments(qd) if _compact(B) else (B.reshape(9, -1) @ qd).reshape(3, 3)  # G_ij = int rho (N q')_i rho_P,j
        return self.C @ (2.0 * (np.trace(G) * wP - G @ wP))

    # ------------------------------------------------------------------ full-dof maps
    def expand(self, q):
        """Free-dof vector of the plate for elastic coordinates q (identity for the full model)."""
        return q

    def project(self, f):
        """Elastic-coordinate load of a free-dof load vector f (identity for the full model)."""
        return f

    def nodal(self, q):
        """Full nodal dof array (n_nodes, 6): w, w_x, w_y, w_xy, u, v."""
        U = np.zeros(self.fe.n)
        U[self.fe.free] = self.expand(q)
        return U.reshape(-1, 6)

    #: the hinges' damping matrix on the elastic coordinates (a wing's, WingBody), None for a plate
    D_joint = None

    # ------------------------------------------------------------------ a turning frame (drives)
    def _keep_reference(self):
        if getattr(self, "C_ref", None) is None:
            rP = self.rP
            self.C_ref, self.rP_ref = self.C.copy(), rP.copy()
            #: B0 and J00 without their root terms (wing-fixed, the same at every drive angle)
            self._B0_loc = self.B0 - np.einsum("ik,j->ijk", self.Sbar, rP)
            self._J0_loc = self.J00 - (self.mass * np.outer(rP, rP) + np.outer(rP, self.s0) + np.outer(self.s0, rP))

    def set_axes(self, C):
        """Turn the body's axes to C (hub axes; a drive's rotation about an axis through the root):
        rP = C^T r_root changes, and with it the invariants that hold it, B0 and J00."""
        self._keep_reference()
        self.C = np.asarray(C, dtype=float)
        rP = self.C.T @ self.root
        self.rP = rP
        self.B0 = self._B0_loc + np.einsum("ik,j->ijk", self.Sbar, rP)
        self.J00 = self._J0_loc + self.mass * np.outer(rP, rP) + np.outer(rP, self.s0) + np.outer(self.s0, rP)

    @property
    def n_panels(self) -> int:
        return len(self.fe.panels)

    @property
    def is_wing(self) -> bool:
        """The body is a WingFE's (hinged panels, or one hinged panel), not a plate clamped to the hub."""
        return bool(getattr(self.fe, "is_wing", False))

    def panel_fields(self, q):
        """Per panel: its full nodal dof array (n_nodes, 6) of the elastic coordinates q."""
        if not self.is_wing:
            return [self.nodal(q)]
        return [U.reshape(-1, 6) for U in self.fe.panel_values(self.expand(q))]

    def panel_project(self, k, rows):
        """Elastic-coordinate rows of rows (m, n_k) on panel k's full dofs (e.g. a point's
        interpolation): the transpose of :meth:`panel_fields`."""
        rows = np.atleast_2d(rows)
        g = self.fe.gathers()[k]
        keep = g >= 0
        out = np.zeros((rows.shape[0], self.fe.free.size))      # g: the position among the free dofs
        np.add.at(out.T, g[keep], rows[:, keep].T)
        return self.project(out.T).T

    def panel_states(self, q, qd, qdd):
        """Per panel: (a body with the panel's invariants, its q, q', q'') -- this body itself for a
        one-panel body, each panel's own FlexiblePlate for a wing (the root and hinge loads)."""
        return [(self, q, qd, qdd)]


def _compact(B) -> bool:
    """B in the device path's compact rows (device_products.DirectionalB), not a (3, 3, nf) array."""
    return not isinstance(B, np.ndarray)


def _projections_device(fe, Phi):
    """(Phi^T S_ij Phi (3 x 3 dense), Phi^T M Phi, Phi^T K Phi (CSR)) of a plate's modes from the device
    products S_ij x = mask_i Ms (mask_j x) and K x (device_products.py), one mode at a time: no host
    S_ij (3.4 s at 580x290) nor host sparse-dense products (6 s)."""
    from .device_products import PlateProducts
    pr = PlateProducts(fe)
    n = Phi.shape[1]
    PJ = np.empty((3, Phi.shape[0], n))               # P_j(Phi_m) = Ms (mask_j Phi_m), free rows
    KPhi = np.empty_like(Phi)
    for m in range(n):
        PJ[:, :, m] = pr.directional(Phi[:, m])
        KPhi[:, m] = pr.stiffness(Phi[:, m])
    S = [[(pr.masks[i][:, None] * Phi).T @ PJ[j] for j in range(3)] for i in range(3)]
    return S, sp.csr_matrix(sum(S[j][j] for j in range(3))), sp.csr_matrix(Phi.T @ KPhi)


class ReducedPlate(FlexiblePlate):
    """The plate's elastic motion in N clamped modes: q_free = Phi eta, Phi M-orthonormal.

    Every invariant is projected once (S_ij -> Phi^T S_ij Phi, B0 -> B0 Phi, Sbar -> Sbar Phi,
    M -> I, K -> diag(w^2)); loads are projected each step (Phi^T f); slopes and deflections are
    expanded back to the full mesh, where the heating and the temperatures stay."""

    def __init__(self, full: FlexiblePlate, n_modes: int, linear_solver="direct"):
        self.full = full
        self.fe = full.fe
        # "krylov": a plate's modes by the multigrid LOBPCG (fe/eigen.py); a wing keeps the direct solve
        with timed("setup_modes"):
            f, V = full.fe.clamped_modes(n_modes) if full.is_wing else full.fe.clamped_modes(n_modes, linear_solver)
        Phi = V[full.fe.free]
        self.omega = 2.0 * np.pi * f              #: [rad/s] the modes' clamped frequencies
        self.Phi = Phi
        self.nf = Phi.shape[1]
        self.C, self.root, self.rP = full.C, full.root, full.rP
        from ..fe.blocks import on_device                       # the eigensolver's policy: CUDA
        with timed("setup_projections"):
            if not full.is_wing and linear_solver == "krylov" and on_device(self.fe.device):
                S, self.M, self.K = _projections_device(self.fe, Phi)
            else:
                S = [[Phi.T @ (full.S[i][j] @ Phi) for j in range(3)] for i in range(3)]
                self.M, self.K = (sp.csr_matrix(Phi.T @ (A @ Phi)) for A in (full.M, full.K))
        self.S = [[sp.csr_matrix(S[i][j]) for j in range(3)] for i in range(3)]
        from ..fe.assembly import PatternStack
        self.S_stack = PatternStack([self.S[i][j] for i in range(3) for j in range(3)])
        self.Sbar = full.Sbar @ Phi
        self.B0 = full.B0 @ Phi
        self.mass, self.s0, self.J00 = full.mass, full.s0, full.J00
        if full.D_joint is not None:
            self.D_joint = sp.csr_matrix(Phi.T @ (full.D_joint @ Phi))
        if not full.is_wing:
            self._device_basis()

    def set_axes(self, C):
        FlexiblePlate.set_axes(self, C)
        self.full.set_axes(C)

    def panel_states(self, q, qd, qdd):
        if not self.is_wing:
            return [(self, q, qd, qdd)]
        return self.full.panel_states(self.expand(q), self.expand(qd), self.expand(qdd))

    def _device_basis(self):
        """The modes over all mesh dofs, (N, n) on the plate's device, for the per-step projection of
        the thermal loads and the expansion of the slopes (kernels/reduced.py)."""
        import warp as wp
        fe = self.fe
        dev = fe.device
        basis = np.zeros((self.nf, fe.n))
        basis[:, fe.free] = self.Phi.T
        self._basis = wp.array(basis, dtype=wp.float64, device=dev)
        from ..kernels import reduced as kr
        self._projector = kr.Projector(self.nf, fe.n, dev)
        self._q = wp.zeros(self.nf, dtype=wp.float64, device=dev)

    def project_device(self, f_full) -> np.ndarray:
        """Phi^T f for a device full-mesh load vector (only the N modal loads cross to the host)."""
        from ..kernels import reduced as kr
        return self._projector(self._basis, f_full).numpy().copy()

    def slopes_device(self, q, out):
        """(w, w_x, w_y, w_xy) per node of the modal coordinates q into the device array out (n_nodes, 4)."""
        from ..kernels import reduced as kr
        self._q.assign(np.ascontiguousarray(q, dtype=np.float64))
        return kr.expand_slopes(self._basis, self._q, out, self.fe.device)

    def expand(self, q):
        return self.Phi @ q

    def project(self, f):
        return self.Phi.T @ f


class WingBody(FlexiblePlate):
    """Invariants of a hinged wing (fe/wing.WingFE): those of its panels, each a FlexiblePlate on its
    own free dofs, gathered onto the wing's dofs (the shape integrals are sums over the panels; the
    panels share the wing's axes C).  The root is the wing's (where the drive meets the hub)."""

    def __init__(self, fe, lengths, width):
        self.fe = fe
        self.C = np.asarray(fe.C_BP, dtype=float)
        self.root = np.asarray(fe.root, dtype=float)
        self.rP = self.C.T @ self.root
        self.nf = fe.n
        self.panel_bodies = [FlexiblePlate(p, L, width) for p, L in zip(fe.panels, lengths)]
        #: per panel: the wing dof of each of the panel's free dofs
        self.panel_dofs = [g[p.free] for g, p in zip(fe.gathers(), fe.panels)]
        P = [sp.csr_matrix((np.ones(d.size), (np.arange(d.size), d)), shape=(d.size, self.nf)) for d in self.panel_dofs]
        zero = sp.csr_matrix((self.nf, self.nf))
        self.S = [[sum((Pk.T @ pb.S[i][j] @ Pk for Pk, pb in zip(P, self.panel_bodies)), zero).tocsr()
                   for j in range(3)] for i in range(3)]
        for row in self.S:
            for m in row:
                m.eliminate_zeros()
        from ..fe.assembly import PatternStack
        self.S_stack = PatternStack([self.S[i][j] for i in range(3) for j in range(3)])
        self.Sbar = sum(pb.Sbar @ Pk for pb, Pk in zip(self.panel_bodies, P))
        self.B0 = sum(np.asarray(pb.B0.reshape(9, -1) @ Pk).reshape(3, 3, -1) for pb, Pk in zip(self.panel_bodies, P))
        self.M = fe.M
        self.K = fe.K
        self.D_joint = fe.D_hinge if fe.D_hinge.nnz else None
        self.mass = sum(pb.mass for pb in self.panel_bodies)
        self.s0 = sum(pb.mass * (pb.rP - self.rP) + pb.s0 for pb in self.panel_bodies)
        self.J00 = sum(pb.J00 for pb in self.panel_bodies)

    def set_axes(self, C):
        FlexiblePlate.set_axes(self, C)
        for pb in self.panel_bodies:
            pb.set_axes(C)

    def panel_states(self, q, qd, qdd):
        U, Ud, Udd = (self.expand(x) for x in (q, qd, qdd))
        return [(pb, U[d], Ud[d], Udd[d]) for pb, d in zip(self.panel_bodies, self.panel_dofs)]
