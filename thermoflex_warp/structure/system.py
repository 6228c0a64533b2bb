"""The satellite's structure: a rigid hub and flexible plates in the floating frame of reference.

Unknowns (DESIGN.md section 2, Bodies): the hub position R [m, inertial axes of the
free-falling frame that follows the centre of mass], the hub attitude A (angular velocity
w in hub axes, rotation-vector update), and the elastic coordinates q of every plate's
free dofs.  With u_bar the hub-axes position of a plate point, the equations are

    m R''  - A S~ w' + A Sb q''                         = -A (w x (w x S) + 2 w x (Sb q'))
    S~ A^T R'' + I w' + M_wf q''                         = tau - w x I w - sum 2 int rho u_bar x (w x N_bar q')
    Sb^T A^T R'' + M_wf^T w' + M_ff q''                  = f_T - f_cf(w, q) - f_cor(w, q') - D q' - (K + Kg) q

with S = int rho u_bar (first moment), Sb = int rho N_bar, I the inertia about the hub
origin and M_wf = int rho skew(u_bar) N_bar, all functions of q (bodies.py), and the
geometric stiffness Kg of section 'Geometric stiffening' below.  See docs/structure.md.

Geometric stiffening (a quasi-static prestress model, not Liu & Hong's 2004 coupling terms): the bending
dofs see Kg(N) with N the quasi-static membrane stress resultants of the in-plane
inertial loads (frame acceleration, Euler, centrifugal: linear in a_P, w'_P and the six
products W_ij of W = skew(w_P)^2) and, in the coupled model, of the thermal strain.
Unit-load membrane solutions and their Kg are precomputed; each step combines them.
"""
import functools

import numpy as np
import scipy.sparse as sp
import warp as wp

from .bodies import FlexiblePlate, ReducedPlate
from .drives import SunTrackingDrive, drives_of, relative_momentum, relative_terms, sun_target
from .drives import _wrap as _wrap_angle
from .modal import ModalDamping, modal_damping_matrix, reduced_modal_damping
from ..fe.mesh import PlateMesh
from ..fe.plate import PlateFE, bfs_value
from ..rotations import skew, skew_square
from .stiffening import PlateStiffening, ReducedStiffening

class Structure:
    """Hub + plates: mass matrix, forces and momenta of the floating-frame model."""

    def __init__(self, case, device="cpu", stiffening=None, meshes=None, drives=None):
        self.case = case
        self.device = device
        self.hub_mass = float(case.hub.mass)
        self.hub_inertia = np.array(case.hub.inertia, dtype=float)
        #: the wings (config.wings.WingLayout): one flexible body each; a [[plate]] is a one-panel wing
        self.layout = case.layout()
        #: one Drive a wing (structure/drives.py; None for a [[plate]]); the moving ones turn their body
        self.drives = drives_of(self.layout) if drives is None else drives
        self._moving = [k for k, d in enumerate(self.drives) if d is not None and d.moving]
        #: the wings whose drive is a sun-tracking servo (its state rides in State.drive)
        self.servos = [k for k, d in enumerate(self.drives) if isinstance(d, SunTrackingDrive)]
        self._relative = {}                #: body -> (Omega, Omega') [rad/s, rad/s^2, hub axes] at _time
        self._time = None
        self.meshes = [PlateMesh.from_plate(pl) if meshes is None else meshes[i] for i, pl in enumerate(case.plates)]
        #: per plate (panel): (its body, its panel index in the body)
        self.panel_of = {}
        self.bodies = []
        for w, lay in enumerate(self.layout):
            for k, p in enumerate(lay.plates):
                self.panel_of[p] = (w, k)
            self.bodies.append(self._body(case, lay, device, [self.meshes[p] for p in lay.plates]))
        self.n_modes = int(case.structure.modes)
        self.stiffening = case.structure.geometric_stiffening if stiffening is None else stiffening
        # the membrane solves on the device with the device solves ("krylov"; plates clamped to the hub)
        device_solve = case.solver.linear_solver == "krylov" and not any(b.is_wing for b in self.bodies)
        self.stiff = [PlateStiffening(b, device_solve) for b in self.bodies] if self.stiffening else None
        if self.n_modes > 0:                       # the fast path: N clamped modes per plate
            full = self.bodies
            self.bodies = [ReducedPlate(b, self.n_modes, case.solver.linear_solver) for b in full]
            if self.stiff is not None:
                self.stiff = [ReducedStiffening(s, b) for s, b in zip(self.stiff, self.bodies)]
        for k in self.servos:                      # the servo's inertia: the rotor's and the wing's about the axis
            d, b, r = self.drives[k], self.bodies[k], np.asarray(self.layout[k].root, dtype=float)
            S0 = b.first_moment(np.zeros(b.nf))
            J = b.C @ b.second_moment_P(np.zeros(b.nf)) @ b.C.T - np.outer(S0, r) - np.outer(r, S0) + b.mass * np.outer(r, r)
            d.J = d.drive_inertia + float(np.trace(J) - d.axis @ J @ d.axis)
            p0 = self.layout[k].plates[0]
            d.aim(self.meshes[p0].C_BP, case.plates[p0].cell_face)
        #: the full model's sparse products on the device (device_products.py) and its geometric stiffness
        #: as membrane resultants there (ResultantKg, resultant_kg.py), where the structure's solves are
        #: the device ones ("krylov", every body a plate clamped to the hub with a multigrid hierarchy:
        #: the conditions of solvers/structural_krylov.ineligible); host SciPy matrices otherwise (and the
        #: "direct" default)
        from ..fe.device_matrices import plate_ineligible
        self.on_device = (self.n_modes == 0 and case.solver.linear_solver == "krylov"
                          and not any(b.is_wing or b.D_joint is not None or plate_ineligible(b.fe) is not None
                                      for b in self.bodies))
        self.kg_resultants = bool(self.stiffening) and self.on_device
        self._kg_plates = None
        if self.on_device:
            from .device_products import PlateProducts
            for b in self.bodies:
                b.products = PlateProducts(b.fe)
        sizes = [b.nf for b in self.bodies]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        self.nf = int(self.offsets[-1])
        self.mass = self.hub_mass + sum(b.mass for b in self.bodies)
        self.M_ff = _block_diag([b.M for b in self.bodies])      # one plate: its arrays, not copies
        #: M_ff as the operator of the Newton's residual: the matrix, or its device products
        self.mass_operator = self.M_ff
        if self.on_device:
            from .device_products import DeviceMass
            self.mass_operator = DeviceMass([b.products for b in self.bodies], np.concatenate(
                [[0], np.cumsum([b.nf for b in self.bodies])]))
        self.K_ff = _block_diag([b.K for b in self.bodies])
        d = case.damping
        #: the hinges' dampers (wings), added to D_ff
        self.D_joint = None
        if any(b.D_joint is not None for b in self.bodies):
            self.D_joint = _block_diag([b.D_joint if b.D_joint is not None else sp.csr_matrix((b.nf, b.nf))
                                        for b in self.bodies])
        #: the full model's low-rank modal damping (modal.ModalDamping), None without one; the reduced
        #: model's is the diagonal 2 zeta_i omega_i, added to D_ff
        self.modal = None
        self._D_modal = None
        ratios = d.ratios()
        if ratios and self.n_modes > 0:
            self._D_modal = sp.csr_matrix(reduced_modal_damping(self, ratios))
        elif ratios:
            self.modal = ModalDamping(self, ratios)

    @functools.cached_property
    def D_ff(self) -> sp.csr_matrix:
        """The elastic dofs' damping matrix: Rayleigh a_R M + b_R K, the hinges' dampers, the reduced
        model's modal damping (built on first use: the device path forms D q' from its products and
        never asks for it; two 1e6-dof sparse sums of the setup otherwise)."""
        d = self.case.damping
        D = (float(d.rayleigh_mass) * self.M_ff + float(d.rayleigh_stiffness) * self.K_ff).tocsr()
        for extra in (self.D_joint, self._D_modal):
            if extra is not None:
                D = (D + extra).tocsr()
        return D

    @staticmethod
    def _body(case, lay, device, meshes):
        """The flexible body of one wing (its panels' meshes): a FlexiblePlate for a plate clamped to
        the hub (today's model), a WingBody (fe/wing.py) for hinged panels."""
        if lay.simple:
            p = lay.plates[0]
            pl = case.plates[p]
            fe = PlateFE(meshes[0], pl, case.section_of(p), device, stack=case.stack_of(p))
            return FlexiblePlate(fe, pl.length, pl.width)
        from ..fe.wing import WingFE
        from .bodies import WingBody
        fes = []
        for k, p in enumerate(lay.plates):
            support = "none" if k > 0 else ("clamped" if lay.joints[0].latched else "hinged")
            fes.append(PlateFE(meshes[k], case.plates[p], case.section_of(p), device, stack=case.stack_of(p),
                               support=support))
        fe = WingFE(fes, lay.joints, lay.root)
        return WingBody(fe, [case.plates[p].length for p in lay.plates], case.plates[lay.plates[0]].width)

    def plate_fields(self, q):
        """Per plate (panel, case.plates order): its full nodal dof array (n_nodes, 6) of q."""
        out = [None] * len(self.meshes)
        for lay, b, qb in zip(self.layout, self.bodies, self.split(q)):
            for p, U in zip(lay.plates, b.panel_fields(qb)):
                out[p] = U
        return out

    def set_time(self, t):
        """Turn the bodies of moving drives to their axes at time t [s] (and keep their relative
        angular velocity and acceleration): every later call sees the structure at t."""
        if not self._moving or self._time == t:
            return
        self._time = t
        for k in self._moving:
            d, b = self.drives[k], self.bodies[k]
            _, rate, acc = d.kinematics(t)
            b._keep_reference()
            b.set_axes(d.rotation(t) @ b.C_ref)
            self._relative[k] = (rate * d.axis, acc * d.axis)

    def begin_drive_step(self, t, h, drive, A, w, sun):
        """Plan the sun-tracking drives' motion over [t, t + h] from their state ``drive`` ((n_wings, 3):
        angle [rad], rate [rad/s], reference [rad]), the hub attitude A and rate w and the sun direction
        (inertial)."""
        for k in self.servos:
            d = self.drives[k]
            target, rate = sun_target(d, d.C_ref, A, w, sun)
            d.begin_step(t, h, drive[k, 0], drive[k, 1], drive[k, 2], target, rate)
        self._time = None                    # the drives' motion changed: turn the bodies afresh

    def drive_state(self, t):
        """(drive angles [rad], their rates [rad/s]) of the wings at time t (0 for a [[plate]])."""
        kin = [(0.0, 0.0, 0.0) if d is None else d.kinematics(t) for d in self.drives]
        return np.array([k[0] for k in kin]), np.array([k[1] for k in kin])

    def drive_array(self, t, A=None, w=None, sun=None):
        """The State's drive field at t: (n_wings, 3) angle [rad], rate [rad/s] and the servo's reference
        [rad] (structure/drives.py); None without servos.  At the start (A, w, sun given) the drives are
        at rest at their initial angle and the references at the target."""
        if not self.servos:
            return None
        phi, rate = self.drive_state(t)
        ref = phi.copy()
        for k in self.servos:
            d = self.drives[k]
            if sun is not None:
                phi[k], rate[k] = d.phi0, 0.0
                ref[k] = d.phi0 + _wrap_angle(sun_target(d, d.C_ref, A, w, sun)[0] - d.phi0)
            else:
                ref[k] = d.reference(t)
        return np.column_stack([phi, rate, ref])

    @property
    def n_hinges(self) -> int:
        """The joints of the [[wing]]s (one at each panel's inboard edge; [[plate]]s have none)."""
        return sum(lay.n_panels for lay in self.layout if lay.section is not None)

    def damping_force(self, qd):
        """D q' [N] (Rayleigh and modal)."""
        f = self.D_ff @ qd
        if self.modal is not None:
            f = f + self.modal.force(qd)
        return f

    def damping_matrix(self, ratios=None):
        """Dense D (Rayleigh + modal) of the case, or with the modal ratios ``ratios`` (a list, lowest
        mode first) in place of the case's."""
        d = self.case.damping
        D = (float(d.rayleigh_mass) * self.M_ff + float(d.rayleigh_stiffness) * self.K_ff).toarray()
        if self.D_joint is not None:
            D = D + self.D_joint.toarray()
        return D + modal_damping_matrix(self, d.ratios() if ratios is None else list(ratios))

    def bending_membrane_groups(self):
        """Indices of the out-of-plane (w and its slopes) and in-plane (u, v) free dofs of the full
        model, which its M and Kg do not couple (flat plates), nor its K unless a laminate has B != 0
        (linalg's split solves check the coupling block and fall back); None for the reduced model."""
        if self.n_modes != 0:
            return None
        groups = [b.fe.free_groups() for b in self.bodies]
        return [np.concatenate([off + g[k] for off, g in zip(self.offsets, groups)]) for k in range(2)]

    def split(self, q):
        return [q[self.offsets[i]:self.offsets[i + 1]] for i in range(len(self.bodies))]

    # ------------------------------------------------------------------ kinematic quantities
    def state_terms(self, q):
        """Per-plate B(q) and the system's first moment S, inertia I (hub origin) and M_wf, Sb."""
        Bs = [b.B(qp) for b, qp in zip(self.bodies, self.split(q))]
        S = sum(b.first_moment(qp) for b, qp in zip(self.bodies, self.split(q)))
        I = self.hub_inertia + sum(b.inertia(qp, B) for b, qp, B in zip(self.bodies, self.split(q), Bs))
        Mwf = _hstack([b.rotation_coupling(B) for b, B in zip(self.bodies, Bs)])
        Sb = _hstack([b.translation_coupling() for b in self.bodies])
        return Bs, S, I, Mwf, Sb

    def rigid_block(self, A, S, I, Mwf, Sb):
        """(6 x 6) rigid block and (6 x nf) coupling of the mass matrix, unknowns (R'' inertial, w' hub)."""
        St = skew(S)
        Mrr = np.zeros((6, 6))
        Mrr[:3, :3] = self.mass * np.eye(3)
        Mrr[:3, 3:] = -A @ St
        Mrr[3:, :3] = St @ A.T
        Mrr[3:, 3:] = I
        Mrf = np.empty((6, Sb.shape[1]))         # [A Sb; Mwf], formed in place (no temporary, no vstack copy)
        np.matmul(A, Sb, out=Mrf[:3])
        Mrf[3:] = Mwf
        return Mrr, Mrf

    def mass_matrix(self, A, q):
        """Full mass matrix (dense borders + sparse elastic block) as a sparse matrix."""
        Bs, S, I, Mwf, Sb = self.state_terms(q)
        Mrr, Mrf = self.rigid_block(A, S, I, Mwf, Sb)
        return sp.bmat([[sp.csr_matrix(Mrr), sp.csr_matrix(Mrf)], [sp.csr_matrix(Mrf.T), self.M_ff]], format="csr")

    def momenta(self, A, R, Rd, w, q, qd):
        """(linear momentum [N s], angular momentum about the system centre of mass [N m s]), inertial axes."""
        Bs, S, I, Mwf, Sb = self.state_terms(q)
        v_rel = np.cross(w, S) + Sb @ qd                 # int rho (w x u_bar + N_bar q'), hub axes
        h_rel = I @ w + Mwf @ qd
        for k, (Om, _) in self._relative.items():         # the drives' turns relative to the hub
            dv, dh = relative_momentum(self.bodies[k], Om, self.split(q)[k], Bs[k])
            v_rel, h_rel = v_rel + dv, h_rel + dh
        p = self.mass * Rd + A @ v_rel
        H_O = self.mass * np.cross(R, Rd) + np.cross(R, A @ v_rel) + np.cross(A @ S, Rd) + A @ h_rel
        r_c = R + A @ S / self.mass
        return p, H_O - np.cross(r_c, p)

    # ------------------------------------------------------------------ forces
    def geometric_stiffness(self, A, Rdd, w, wd):
        """Block-diagonal Kg (free dofs) of the inertial membrane loads for the current frame motion
        (the thermal prestress comes from :meth:`thermal_state`)."""
        if not self.stiffening:
            return None
        a_hub = A.T @ Rdd
        frames = []
        for k, b in enumerate(self.bodies):
            if k not in self._relative:
                frames.append((b.C.T @ a_hub, b.C.T @ wd, b.C.T @ w))
                continue
            # a turning wing: the frame's own rate w + Omega, acceleration w' + Omega' + w x Omega, origin
            # on the drive axis at r; the unit loads hold the reference root term rP_ref (drives.py)
            Om, Omd = self._relative[k]
            ww, wwd = w + Om, wd + Omd + np.cross(w, Om)
            r = b.root
            a_root = a_hub + np.cross(wd, r) + np.cross(w, np.cross(w, r))
            wP, wdP = b.C.T @ ww, b.C.T @ wwd
            E_P = skew(wdP) + skew_square(wP)
            frames.append((b.C.T @ a_root - E_P @ b.rP_ref, wdP, wP))
        if self.kg_resultants:
            return self._resultant_kg([p.resultants(st.inertial_resultants(*f))
                                       for p, st, f in zip(self.kg_plates, self.stiff, frames)])
        return _block_diag([st.inertial(*f) for st, f in zip(self.stiff, frames)])

    @property
    def kg_plates(self):
        """Per body its device geometric stiffness (resultant_kg.PlateKg), built on first use."""
        if self._kg_plates is None:
            from .resultant_kg import PlateKg
            self._kg_plates = [PlateKg(b.fe) for b in self.bodies]
        return self._kg_plates

    def _resultant_kg(self, N):
        from .resultant_kg import ResultantKg
        return ResultantKg(self.kg_plates, N, self.offsets)

    def elastic_forces(self, w, q, qd, Bs, Kg=None, f_ext=None):
        """f_ext - f_cf - f_cor - D q' - (K + Kg) q (free dofs)."""
        if self.on_device:          # D = a_R M + b_R K (device_products.py)
            d = self.case.damping
            aR, bR = float(d.rayleigh_mass), float(d.rayleigh_stiffness)
            f = -self._products(lambda p, x: p.stiffness(x), q + bR * qd if bR else q)   # K (q + b_R q')
            if aR:
                f -= aR * self._products(lambda p, x: p.mass(x), qd)
        else:
            f = -(self.D_ff @ qd) - (self.K_ff @ q)
        if self.modal is not None:
            f -= self.modal.force(qd)
        if Kg is not None:
            f -= Kg @ q
        parts = []
        for k, (b, qp, qdp, B) in enumerate(zip(self.bodies, self.split(q), self.split(qd), Bs)):
            fk = b.centrifugal(w, B) + b.coriolis(w, qdp)
            if k in self._relative:
                fk = fk + relative_terms(b, *self._relative[k], w, qp, qdp, B)[2]
            parts.append(fk)
        f -= np.concatenate(parts)
        if f_ext is not None:
            f += f_ext
        return f

    def _products(self, op, x):
        """op(plate products, the plate's part of x) over the bodies, concatenated (device_products.py)."""
        return np.concatenate([op(b.products, xb) for b, xb in zip(self.bodies, self.split(x))])

    def rigid_forces(self, A, w, q, qd, Bs, S, I, Sb, torque=None):
        """(Q_R inertial [N], Q_w hub [N m]) right-hand sides of the rigid equations."""
        QR = -A @ (np.cross(w, np.cross(w, S)) + 2.0 * np.cross(w, Sb @ qd))
        Qw = -np.cross(w, I @ w)
        for b, qdp, B in zip(self.bodies, self.split(qd), Bs):
            Qw -= b.gyroscopic_moment(w, qdp, B)
        for k, rel in self._relative.items():
            F, M, _ = relative_terms(self.bodies[k], *rel, w, self.split(q)[k], self.split(qd)[k], Bs[k])
            QR = QR - A @ F
            Qw = Qw - M
        if torque is not None:
            Qw += torque
        return QR, Qw

    def coriolis_matrix(self, w):
        return _block_diag([b.coriolis_matrix(w) for b in self.bodies])

    def centrifugal_stiffness(self, w):
        """d f_cf / d q = sum_ij W_ij S_ij (the centrifugal softening of the conventional model)."""
        blocks = []
        for b in self.bodies:
            wP = b.C.T @ w
            W = skew_square(wP)
            blocks.append(b.S_stack.combine(W.ravel()))
        return _block_diag(blocks)

    def thermal_state(self, T_plates):
        """(elastic load vector, thermal-prestress Kg or None) of the plates' (T0, T1) fields (one per
        plate, case.plates order), with one thermal-load kernel launch per plate."""
        loads, kgs = [], []
        reduced = self.n_modes > 0
        for i, (b, lay) in enumerate(zip(self.bodies, self.layout)):
            if b.is_wing:                           # a wing: its panels' loads scattered on the host
                Ts = [T_plates[p] for p in lay.plates]
                if isinstance(Ts[0], wp.array):
                    Ts = [T.numpy() for T in Ts]
                f_free = b.fe.thermal_load(Ts)
                loads.append(b.project(f_free))
                if self.stiffening:
                    kgs.append(self.stiff[i].thermal(Ts) if reduced else self.stiff[i].thermal_from_load(f_free))
                continue
            T = T_plates[lay.plates[0]]
            if isinstance(T, wp.array):             # device temperatures (krylov): the load stays there
                f_dev = b.fe.thermal_load_device(T)
                f_free = None if reduced else f_dev.numpy()[b.fe.free]
                loads.append(b.project_device(f_dev) if reduced else f_free)
            else:
                f_free = b.fe.thermal_load(T)[b.fe.free]
                loads.append(b.project(f_free))
            if self.kg_resultants:
                kgs.append(self.kg_plates[i].resultants(self.stiff[i].thermal_resultants(f_free)))
            elif self.stiffening:
                kgs.append(self.stiff[i].thermal_fast(T) if reduced else self.stiff[i].thermal_from_load(f_free))
        if self.kg_resultants:
            return np.concatenate(loads), self._resultant_kg(kgs)
        Kg = _block_diag(kgs) if self.stiffening else None
        return np.concatenate(loads), Kg

    def thermal_loads(self, T_plates):
        """Elastic-dof load vector of the thermal resultants (free dofs)."""
        return self.thermal_state(T_plates)[0]

    # ------------------------------------------------------------------ outputs
    def root_loads(self, A, Rdd, w, wd, q, qd, qdd, external=None):
        """(forces [N], moments [N m]), each (n_wings, 3) in wing axes: the load the hub applies to
        each wing (a [[plate]]: a one-panel wing) at its root, the moment about the root point r_root.
        From the momentum balance of each panel in the floating frame (docs/structure.md, 'Root
        loads'), a_hub = A^T R'' (hub axes):

            F   = m a_hub + w' x S + w x (w x S) + 2 w x (Sb q') + Sb q''                    - F_ext
            M_O = S x a_hub + I w' + w x (I w) + 2 int rho u x (w x u') + M_wf q''          - M_ext,O
            M_root = M_O - r_root x F

        (S, I, M_wf, Sb the panel's first moment, inertia about the hub origin, rotation and translation
        couplings; thermal loads are internal and do not appear), summed over the wing's panels.
        ``external``: per plate (F_ext, M_ext,O) in hub axes (CaseLoads.on_plates) or None."""
        F, M, _ = self.joint_loads(A, Rdd, w, wd, q, qd, qdd, external)
        return F, M

    def joint_loads(self, A, Rdd, w, wd, q, qd, qdd, external=None, balance=False):
        """(root forces, root moments, hinge moments): :meth:`root_loads` and, for each joint of the
        [[wing]]s (one at each panel's inboard edge, wing by wing, inboard first), the moment [N m]
        about the hinge line (the wing's y axis) that the inboard side applies to the panels outboard of
        it.  A line hinge's is its law, (k_h r . U + c_h r . U') / W = k_h d + c_h d' (d the mean rotation
        jump w_x,out - w_x,in, fe/wing.py); a latched joint's comes from the outboard panels' momentum
        balance about the hinge-line midpoint (panel k's root), as the root loads do (it carries the
        integrator's acceleration error, O(h) at a step's end).  ``balance``: the momentum balance for
        every joint (the check of the model: at consistent accelerations it equals the hinge law,
        tests/test_wings.py)."""
        a_hub = np.asarray(A).T @ np.asarray(Rdd)
        forces, moments, hinges = [], [], []
        for k, (b, lay, qb, qdb, qddb) in enumerate(zip(self.bodies, self.layout, self.split(q), self.split(qd),
                                                        self.split(qdd))):
            parts = []
            for p, (pb, qp, qdp, qddp) in zip(lay.plates, b.panel_states(qb, qdb, qddb)):
                B = pb.B(qp)
                S = pb.first_moment(qp)
                I = pb.inertia(qp, B)
                Sb = pb.translation_coupling()
                Fp = (pb.mass * a_hub + np.cross(wd, S) + np.cross(w, np.cross(w, S)) + 2.0 * np.cross(w, Sb @ qdp)
                      + Sb @ qddp)
                Mp = (np.cross(S, a_hub) + I @ wd + np.cross(w, I @ w) + pb.gyroscopic_moment(w, qdp, B)
                      + pb.rotation_coupling(B) @ qddp)
                if k in self._relative:                  # the drive's turn
                    Fe, Me, _ = relative_terms(pb, *self._relative[k], w, qp, qdp, B)
                    Fp, Mp = Fp + Fe, Mp + Me
                if external is not None:
                    Fp = Fp - external[p][0]
                    Mp = Mp - external[p][1]
                parts.append((Fp, Mp, self.meshes[p].root))
            Fw, Mw = sum(x[0] for x in parts), sum(x[1] for x in parts)
            forces.append(b.C.T @ Fw)
            moments.append(b.C.T @ (Mw - np.cross(b.root, Fw)))
            if lay.section is not None:
                fe = b.fe
                U = Ud = None
                for k in range(len(parts)):
                    joint = lay.joints[k]
                    if balance or joint.latched or not fe.is_wing:
                        Fk, Mk = sum(x[0] for x in parts[k:]), sum(x[1] for x in parts[k:])
                        hinges.append(float((b.C.T @ (Mk - np.cross(parts[k][2], Fk)))[1]))
                        continue
                    if U is None:
                        U, Ud = b.expand(qb), b.expand(qdb)
                    r = fe.hinge_rows[k]
                    hinges.append(float((joint.hinge_stiffness * (r @ U) + (joint.hinge_damping or 0.0) * (r @ Ud))
                                        / fe.width))
        return np.array(forces), np.array(moments), np.array(hinges)

    def tip_deflections(self, q):
        """Normal deflection w at each plate's free-edge midpoint [m, plate axes] (BFS interpolation):
        linear in q, so each plate's is one row of its body's elastic coordinates (:meth:`_tip_rows`,
        built once), without the full nodal field (a 1e6-entry expansion a step at 580x290)."""
        rows = self._tip_rows()
        parts = self.split(q)
        return np.array([row @ parts[k] for k, row in rows])

    def _tip_rows(self):
        """Per plate (case.plates order): (its body, the row r with w_tip = r . q_body), from the BFS
        interpolation's 16 dof weights at the tip point mapped onto the body's elastic coordinates."""
        if getattr(self, "_tips", None) is None:
            rows = [None] * len(self.meshes)
            for k, (lay, b) in enumerate(zip(self.layout, self.bodies)):
                for j, p in enumerate(lay.plates):
                    mesh = self.meshes[p]
                    c = np.zeros(mesh.n_structural_dofs)
                    e = mesh.tip_point[0]
                    for dof in np.asarray(mesh.structural_element_dofs[e]):
                        u = np.zeros(mesh.n_structural_dofs)
                        u[dof] = 1.0
                        c[dof] = bfs_value(mesh, u, *mesh.tip_point)
                    rows[p] = (k, np.asarray(b.panel_project(j, c[None, :]))[0])
            self._tips = rows
        return self._tips

    def nodal_slopes_device(self, q, outs):
        """Fill the device arrays ``outs`` (one (n_nodes, 4) per plate) with the slope fields of q:
        expanded on the device for the reduced basis of a plate, copied from the host otherwise."""
        host = None
        for b, lay, qp in zip(self.bodies, self.layout, self.split(q)):
            if self.n_modes > 0 and not b.is_wing:
                b.slopes_device(qp, outs[lay.plates[0]])
                continue
            for p, U in zip(lay.plates, b.panel_fields(qp)):
                outs[p].assign(np.ascontiguousarray(U[:, :4]))
        return outs


def _block_diag(blocks):
    """Block-diagonal CSR of per-plate matrices; one plate: a CSR view of the block's own arrays
    (SciPy's block_diag would copy it through COO, in time and memory; docs/performance-log.md)."""
    if len(blocks) == 1:
        return sp.csr_matrix(blocks[0])
    return sp.block_diag(blocks, format="csr")


def _hstack(blocks):
    """The bodies' (3, nf_k) blocks side by side; one body: its own array (no 24 MB copy at 1e6 dofs)."""
    return blocks[0] if len(blocks) == 1 else np.hstack(blocks)
