"""Geometric stiffening of the plates: the quasi-static membrane prestress and its geometric stiffness.

The bending dofs see Kg(N) with N the quasi-static membrane stress resultants of the in-plane inertial
loads (frame acceleration, Euler, centrifugal: linear in a_P, w'_P and the six products W_ij of
W = skew(w_P)^2) and, in the coupled model, of the thermal strain (docs/structure.md, 'Geometric
stiffening').  Unit-load membrane solutions are precomputed (their element-constant resultants, and
on first use their Kg on a union pattern); each step combines them.  The reduced model projects them
on its modes (ReducedStiffening).  Moved from system.py (its size).
"""
import numpy as np
import scipy.sparse as sp
import warp as wp

from ..fe import linalg
from ..fe.assembly import PatternStack
from .bodies import FlexiblePlate, ReducedPlate
from ..rotations import skew, skew_square

SYM_PAIRS = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]


#: relative residual of the membrane solves by MG-PCG (PlateStiffening.solve_membrane): the membrane
#: displacements, so N and Kg, then differ from SuperLU's by at most kappa(K_mm) 1e-12 relative (the
#: bound tests/test_resultant_kg.py checks), far below the Newton's tolerance
MEMBRANE_RTOL = 1e-12
#: where the many-right-hand-side membrane work (the reduced prestress operator: solve_membrane_columns
#: and prestress_device.py) runs on the device: "cuda" (CUDA devices only: on Warp's single-threaded
#: CPU backend SuperLU's factor and multi-column solve are far faster), "always", "never"
COLUMNS_ON_DEVICE = "cuda"


def membrane_multigrid(fe, nd=2):
    """The device V-cycle for the plate's membrane solves K_mm u_m = F_m (the stiffening's problem: the
    bending dofs held).  ``nd = 2``: on K_mm itself, 2 x 2 blocks of (u, v) (fe/multigrid_membrane.py;
    the single solves); ``nd = 6``: on the constrained K with every bending dof held by the identity
    trick, blockdiag(I, K_mm) in the plate's nodal layout (fe/device_matrices.py; the hierarchy of the
    structure-Krylov backend, solvers/structural_krylov.py), which the many-column block cycle of
    fe/multigrid_block.py takes.  A laminate with B != 0 takes it too: its K_bm block is held out with
    the bending dofs, as in the host's K_mm.  None where it does not apply (a mesh without a coarser
    grid, supports off the rule): SuperLU then."""
    from ..fe import multigrid as mg
    from ..fe.device_matrices import COARSEST_NODES, ODD, PlateOperators, plate_ineligible
    if plate_ineligible(fe) is not None:
        return None
    import copy
    held = mg.fixed_mask(fe.mesh, fe.root_inplane)
    held[:, :4] = True                                   # w and its slopes: the membrane problem alone
    with wp.ScopedDevice(fe.device):
        K = PlateOperators(fe, held).combine(np.zeros((6, 6)), 1.0)
        if nd == 6:
            return copy.copy(mg.plate_hierarchy(fe, COARSEST_NODES, ODD)).set_operator(K)
        from ..fe.multigrid_membrane import MembraneMultigrid, membrane_operator
        hierarchy = mg.plate_hierarchy(fe, COARSEST_NODES, ODD, MembraneMultigrid)
        return copy.copy(hierarchy).set_operator(membrane_operator(K))



class PlateStiffening:
    """Unit-load geometric stiffness matrices of one plate (free dofs).  ``device_solve``: the membrane
    solves by MG-PCG on the device where :func:`membrane_multigrid` applies (else SuperLU's factor):
    one at a time by the 2 x 2 membrane multigrid (:attr:`membrane_mg`), many columns at once by the
    block cycle on the 6 x 6 one (:attr:`multigrid`, built on first use)."""

    #: the relative residual of its MG-PCG membrane solves
    rtol = MEMBRANE_RTOL
    #: the membrane dofs' device free-dof maps (fe/device_matrices.FreeMap, the membrane multigrid's
    #: numbering), made on the first MG solve
    _mem_map = None
    #: the 2 x 2 membrane multigrid of the single solves (None: SuperLU)
    membrane_mg = None
    #: the 6 x 6 hierarchy of the many-column solves, and whether it is still to be built (on first use)
    _mg6 = None
    _mg6_pending = False

    def __init__(self, body: FlexiblePlate, device_solve=False):
        fe = body.fe
        self.body = body
        dirs = fe.direction[fe.free]
        self.mem = fe.free_groups()[1]                 # membrane dofs among the free ones
        self._lu = None
        #: the device V-cycle of the single membrane solves (membrane_multigrid), None: SuperLU
        self.membrane_mg = membrane_multigrid(fe) if device_solve else None
        self._mg6_pending = self.membrane_mg is not None
        loads = []
        for k in range(3):                              # frame acceleration a_P = e_k
            loads.append(-body.Sbar[k])
        for c in range(3):                              # Euler: w'_P = e_c -> body force -(e_c x rho)
            E = skew(np.eye(3)[c])
            loads.append(-np.einsum("ij,ijk->k", E, body.B0))
        for i, j in SYM_PAIRS:                          # centrifugal: W_ij
            E = np.zeros((3, 3))
            E[i, j] = E[j, i] = 1.0
            loads.append(-np.einsum("ij,ijk->k", E, body.B0))
        #: element-constant membrane resultants (Nx, Ny, Nxy) [N/m] of each unit load, (12, ne, 3)
        self.unit_N = []
        for F in loads:
            F = F.copy()
            F[dirs == 2] = 0.0                          # only the in-plane components load the membrane
            N = self._membrane_resultants(F[self.mem], thermal=False)
            self.unit_N.append(np.zeros((fe.n_elements, 3)) if N is None else N.numpy()[:, 0, :].copy())
        self.unit_N = np.array(self.unit_N)
        self._unit = None

    @property
    def multigrid(self):
        """The 6 x 6 membrane multigrid (:func:`membrane_multigrid` with nd = 6) of the many-column solves
        (:meth:`solve_membrane_columns`, structure/prestress_device.py), built on first use; None where
        the membrane solves are SuperLU's.  Setting it to None sends every membrane solve to SuperLU,
        the single ones too (after a failed MG solve, as before the two hierarchies); setting a hierarchy
        sets this one only."""
        if self._mg6_pending:
            self._mg6_pending = False
            self._mg6 = membrane_multigrid(self.body.fe, nd=6)
        return self._mg6

    @multigrid.setter
    def multigrid(self, value):
        self._mg6, self._mg6_pending = value, False
        if value is None:
            self.membrane_mg = None

    @property
    def lu(self):
        """SuperLU's factor of the free membrane stiffness K_mm, built on first use (the reduced model's
        prestress operator solves many right-hand sides with it, prestress.py)."""
        if self._lu is None:
            self._lu = linalg.factorize(self.body.K[self.mem][:, self.mem].tocsc())
        return self._lu

    def solve_membrane(self, Fm):
        """K_mm u_m = Fm (free membrane dofs): MG-PCG on the device with K_mm in 2 x 2 nodal blocks
        (:func:`membrane_multigrid`), to MEMBRANE_RTOL; else, or if that fails, SuperLU."""
        if self.membrane_mg is not None:
            from ..fe import multigrid as mg
            from ..fe.device_matrices import FreeMap
            from ..fe.multigrid_membrane import membrane_dofs
            fe, cyc = self.body.fe, self.membrane_mg
            if self._mem_map is None:
                self._mem_map = FreeMap(membrane_dofs(fe.free[self.mem]), fe.mesh.n_nodes, fe.device, nd=2)
            with wp.ScopedDevice(fe.device):
                b = self._mem_map.to_nodal(Fm)
                x = wp.zeros_like(b)
                its, res = mg.pcg(cyc.levels[0].A, b, x, cyc, MEMBRANE_RTOL, 1000)
            if res <= MEMBRANE_RTOL:
                self.membrane_iterations = its
                return self._mem_map.from_nodal(x)
            import warnings
            warnings.warn(f"membrane MG-PCG stopped at a relative residual {res:.1e} after {its} iterations: "
                          "SuperLU from here on")
            self.multigrid = None
        return self.lu.solve(Fm)

    def columns_on_device(self) -> bool:
        """True where many membrane solves go to the device (:data:`COLUMNS_ON_DEVICE`, a multigrid)."""
        if self.membrane_mg is None or COLUMNS_ON_DEVICE == "never":
            return False
        if not (COLUMNS_ON_DEVICE == "always" or wp.get_device(self.body.fe.device).is_cuda):
            return False                      # the policy says no: the 6 x 6 hierarchy is not built for it
        return self.multigrid is not None

    def solve_membrane_columns(self, G):
        """K_mm Z = G for a host block G (n_mem, c): all columns by one block MG-PCG (fe/multigrid_block.py)
        where :meth:`columns_on_device` (no SuperLU factor of K_mm, 12 s, and its multi-column solve, 22 s
        at 580x290 on an H200 host), else SuperLU's multi-right-hand-side solve."""
        if not self.columns_on_device():
            return self.lu.solve(G)
        from ..fe import multigrid_block as mb
        from ..kernels import multivector as kv
        G = np.asarray(G, dtype=float)
        fe = self.body.fe
        dofs = fe.free[self.mem]
        n, c = fe.mesh.n_nodes, G.shape[1]
        full = np.zeros((fe.n, c))
        full[dofs] = G
        with wp.ScopedDevice(fe.device):             # all columns through one block MG-PCG
            B = wp.array(np.ascontiguousarray(full.reshape(n, 6, c).transpose(0, 2, 1)), dtype=kv.vec6d)
            X = wp.zeros_like(B)
            its, res = mb.block_pcg(mb.BlockCycle(self.multigrid, c), B, X, MEMBRANE_RTOL, 1000)
        if np.all(res <= MEMBRANE_RTOL):
            self.membrane_iterations = int(its.max())
            return X.numpy().transpose(0, 2, 1).reshape(fe.n, c)[dofs]
        import warnings
        warnings.warn(f"membrane block MG-PCG stopped at a relative residual {res.max():.1e}: SuperLU from here on")
        self.multigrid = None
        return self.lu.solve(G)

    @property
    def unit(self):
        """The unit-load Kg (full free dofs) on their union pattern, built on first use (the full
        model; the reduced one contracts unit_N with the mode products instead)."""
        if self._unit is None:
            fe = self.body.fe
            Kgs = []
            for N in self.unit_N:
                Np = wp.array(np.repeat(N[:, None, :], fe.nq, axis=1), dtype=wp.float64, device=fe.device)
                Kgs.append(fe.geometric_stiffness(Np, element_constant=True, free=True).tocsr())
            self._unit = PatternStack(Kgs)
        return self._unit

    def _membrane_resultants(self, Fm, thermal):
        """Device resultants (ne, nq, 3) of the membrane solve for the free membrane load Fm (None
        for a zero mechanical load)."""
        fe = self.body.fe
        if not np.any(Fm) and not thermal:
            return None
        um = self.solve_membrane(Fm)
        U = np.zeros(fe.n)
        U[fe.free[self.mem]] = um
        return fe.membrane_resultants(U, thermal=thermal)        # element-centre values, constant per element

    def _kg_of_membrane_load(self, Fm, thermal):
        fe = self.body.fe
        N = self._membrane_resultants(Fm, thermal)
        if N is None:
            return sp.csr_matrix((self.body.nf, self.body.nf))
        return fe.geometric_stiffness(N, element_constant=True, free=True).tocsr()

    def coefficients(self, a_P, wd_P, w_P):
        W = skew_square(w_P)
        return np.concatenate([a_P, wd_P, [W[i, j] for i, j in SYM_PAIRS]])

    def inertial(self, a_P, wd_P, w_P):
        """Kg of the inertial membrane loads: the unit-load matrices combined by the frame motion."""
        return self.unit.combine(self.coefficients(a_P, wd_P, w_P))

    def inertial_resultants(self, a_P, wd_P, w_P) -> np.ndarray:
        """(ne, 3) element-constant resultants [N/m] of the inertial membrane loads: the unit-load
        resultants combined by the frame motion (Kg of them is :meth:`inertial`, Kg being linear in N)."""
        return np.tensordot(self.coefficients(a_P, wd_P, w_P), self.unit_N, axes=1)

    def thermal_resultants(self, f_free):
        """Device resultants (ne, nq, 3) [N/m] of the thermal membrane state of the free-dof thermal
        load f_free just computed by fe.thermal_load (the buffer is refreshed by the next call)."""
        return self._membrane_resultants(f_free[self.mem], thermal=True)

    def thermal(self, T):
        """Kg of the thermal membrane state for the (T0, T1) field T of this plate (sets fe.NT)."""
        fe = self.body.fe
        return self.thermal_from_load(fe.thermal_load(T)[fe.free])

    def thermal_from_load(self, f_free):
        """Kg for the free-dof thermal load f_free just computed by fe.thermal_load (whose N_T it uses)."""
        return self._kg_of_membrane_load(f_free[self.mem], thermal=True)


class ReducedStiffening:
    """The unit-load and thermal geometric stiffness of a plate projected on its reduced basis."""

    def __init__(self, full: PlateStiffening, body: ReducedPlate):
        from .prestress import ModePairs
        self.full, self.body = full, body
        self.coefficients = full.coefficients
        self._prestress = None
        if body.is_wing:                 # a wing: the unit Kg projected (the mode products are per plate)
            P = body.Phi
            self.pairs = None
            self.unit = PatternStack([sp.csr_matrix(P.T @ (full.unit.combine(np.eye(12)[k]) @ P)) for k in range(12)])
            return
        self.pairs = ModePairs(full.body.fe, body.Phi, device=full.columns_on_device())
        # Phi^T Kg(N_k) Phi by contracting the element-constant unit resultants with the mode products
        self.unit = PatternStack([sp.csr_matrix(K) for K in self.pairs.project_constant(full.unit_N)])

    inertial = PlateStiffening.inertial          # the same combination, of the projected unit matrices

    def thermal(self, T):
        P = self.body.Phi
        return sp.csr_matrix(P.T @ (self.full.thermal(T) @ P))

    @property
    def prestress(self):
        """The thermal-prestress operator (prestress.py): exact, linear in T0, one product a step;
        built on first use (runs without thermal loads never pay for it)."""
        if self._prestress is None:
            from .prestress import ReducedThermalPrestress
            self._prestress = ReducedThermalPrestress(self.full, self.body, pairs=self.pairs)
        return self._prestress

    def thermal_fast(self, T):
        """The same matrix as :meth:`thermal`, from the precomputed operator (T host or device; a
        wing's: the projection of the full Kg, T its panels' host fields)."""
        if self.pairs is None:
            return self.thermal(T)
        return self.prestress.matrix(T)
