"""Finite-element operators of one flexible plate (BFS bending + bilinear membrane).

Assembled once per mesh by the Warp kernels of ``kernels/plate.py`` through a fixed
pattern and gather (``assembly.FixedPattern``); the geometric stiffness and the thermal
loads are re-assembled for new stress resultants or temperatures with the same pattern.

Dof numbering: ``mesh.structural_element_dofs`` (6 per node: w, w_x, w_y, w_xy, u, v);
``free`` lists the dofs off the root supports: w = w_x = 0 on x = 0 (so also w_y = w_xy = 0
there); in-plane u = v = 0 at the root midpoint and u = 0 at the root's +y end ("determinate",
default: statically determinate, free expansion is stress-free), u = 0 along the root and v = 0
at its midpoint ("sliding"), or u = v = 0 along the root ("clamped").
"""
import numpy as np
import scipy.sparse as sp
import warp as wp

from . import linalg
from .assembly import FixedPattern
from ..kernels import plate as kp
from .mesh import DOF_DIRECTION, PlateMesh, gauss_square  # noqa: F401  (DOF_DIRECTION: importable from here)
from ..laminate import Section, StackThermal
from ..timing import timed


class PlateFE:
    """Constant operators of one plate: K (stiffness), M (mass), scalar mass Ms, shape moments."""

    def __init__(self, mesh: PlateMesh, plate, section: Section, device="cpu", stack: StackThermal = None,
                 support="clamped"):
        """``section`` the plate's laminate.Section (case.section_of(i)), ``stack`` its
        through-thickness thermal model (the thermal fields the loads are computed from;
        default the linear T0/T1 model); ``support`` of the root edge: "clamped" (w and its slopes
        held), "hinged" (w and w_y held, the rotation about the edge w_x, w_xy free: a wing's hinged
        inboard panel, fe/wing.py) or "none" (an outboard panel, joined to its neighbour by the
        wing's dof map); the in-plane support of ``plate.root_inplane`` with the first two."""
        self.device = device
        self.mesh = m = mesh
        #: 4 x 4 Gauss points and weights on the unit square (the BFS products are of degree 6)
        self.quadrature = gauss_square(4)
        self.C_BP = m.C_BP
        self.root = np.asarray(m.root, dtype=float)
        self.section = section = Section.coerce(section, getattr(plate, "thickness", None))
        self.stack = stack = stack if stack is not None else section.thermal_model("linear")
        p = kp.PlateProps()
        p.a, p.b, p.m = m.a, m.b, float(section.areal_mass)
        B = section.B if section.coupled else np.zeros((3, 3))     # a symmetric stack's B is round-off: 0
        p.A, p.B, p.D = (wp.mat33d(*np.asarray(X, dtype=float).ravel()) for X in (section.A, B, section.D))
        p.nf = stack.nf
        self.props = p
        self.h = section.h
        #: areal mass [kg/m^2] (rho h of an isotropic plate)
        self.areal_mass = section.areal_mass
        #: the spanwise bending stiffness D11 [N m] (E h^3 / (12 (1 - nu^2)) of an isotropic plate)
        self.D = section.bending_stiffness
        #: B != 0: bending and membrane are coupled (the split factorisations are not exact)
        self.coupled = section.coupled
        self.T_ref = stack.T_ref
        tc = np.concatenate([stack.thermal_N, stack.thermal_M, (stack.T_ref * stack.uniform)[:, None]], axis=1)
        self._tc = wp.array(np.ascontiguousarray(tc), dtype=wp.float64, device=device)
        st, w = self.quadrature
        self.qp = wp.array(st, dtype=wp.float64, device=device)
        self.qw = wp.array(w, dtype=wp.float64, device=device)
        self.nq = st.shape[0]
        self.conn = wp.array(m.connectivity, dtype=wp.int32, device=device)
        self.n = m.n_structural_dofs
        self.pattern = FixedPattern(m.structural_element_dofs, self.n, device=device)
        ne = m.n_elements
        self._origin = wp.array(m.element_origin, dtype=wp.float64, device=device)
        self.K, self.Ms, mom = self.assemble_constant()
        momh = mom.numpy()
        dofs = m.structural_element_dofs
        #: int rho h psi_i * (1, x, y) over the plate, shape (3, n)
        self.moments = np.stack([np.bincount(dofs.ravel(), weights=momh[:, c, :].ravel(), minlength=self.n)
                                 for c in range(3)])
        self.direction = np.tile(DOF_DIRECTION, m.n_nodes)
        same = self.direction[self.Ms.indices] == np.repeat(self.direction, np.diff(self.Ms.indptr))
        self.M = sp.csr_matrix((self.Ms.data * same, self.Ms.indices.copy(), self.Ms.indptr.copy()), shape=self.Ms.shape)
        self.M.eliminate_zeros()
        # root: the bending clamped along the whole root edge (w, w_x, w_y, w_xy); in-plane
        # ([[plate]] root_inplane): "determinate" (default) holds u, v at the root midpoint and u at
        # the root's +y end -- the three in-plane rigid motions, no more, so any free thermal
        # expansion (T0 linear in x and y) is stress-free; "sliding" holds u along the root and v
        # at its midpoint; "clamped" holds u and v along the root (docs/structure.md)
        fixed = np.zeros((m.n_nodes, 6), dtype=bool)
        self.support = support
        if support == "clamped":
            fixed[m.root_nodes, :4] = True
        elif support == "hinged":
            fixed[m.root_nodes, 0] = fixed[m.root_nodes, 2] = True
        elif support != "none":
            raise ValueError(f"support {support!r}: 'clamped', 'hinged' or 'none'")
        self.root_inplane = plate.root_inplane
        mid, end = m.root_nodes[m.ny // 2], m.root_nodes[-1]
        if support == "none":
            pass
        elif self.root_inplane == "clamped":
            fixed[m.root_nodes, 4:6] = True
        elif self.root_inplane == "sliding":
            fixed[m.root_nodes, 4] = True
            fixed[mid, 5] = True
        else:
            fixed[mid, 4:6] = True
            fixed[end, 4] = True
        self.free = np.flatnonzero(~fixed.ravel())
        self._Kg = wp.zeros((ne, 24, 24), dtype=wp.float64, device=device)
        self._G = None                     # unit geometric stiffness of the element (geometric_units)
        self._fT = wp.zeros((ne, 24), dtype=wp.float64, device=device)
        self.NT = wp.zeros((ne, self.nq, 3), dtype=wp.float64, device=device)
        self._N = wp.zeros((ne, self.nq, 3), dtype=wp.float64, device=device)
        self._U = wp.zeros(self.n, dtype=wp.float64, device=device)
        self._T = wp.zeros(stack.nf * m.n_nodes, dtype=wp.float64, device=device)

    def assemble_constant(self):
        """(K, Ms) host CSR matrices and the device shape moments, from the element kernel and the
        gather (the pattern is built once; this is the per-assembly cost)."""
        Ke, Me, mom = self._constant_elements()
        return self.pattern.matrix(Ke), self.pattern.matrix(Me), mom

    def _constant_elements(self):
        """Device element blocks (K_e, Ms_e, shape moments) of the constant operators."""
        ne = self.mesh.n_elements
        Ke = wp.zeros((ne, 24, 24), dtype=wp.float64, device=self.device)
        Me = wp.zeros((ne, 24, 24), dtype=wp.float64, device=self.device)
        mom = wp.zeros((ne, 3, 24), dtype=wp.float64, device=self.device)
        kp.launch_constant(self.qp, self.qw, self._origin, self.props, Ke, Me, mom, self.device)
        return Ke, Me, mom

    def assemble_constant_device(self):
        """(K, Ms) as warp.sparse BSR matrices of 6 x 6 nodal blocks on the plate's device, from the
        element kernel and one gather each (FixedPattern.block_gather): the host CSR of
        :meth:`assemble_constant` entry for entry, with nothing copied to the host."""
        Ke, Me, _ = self._constant_elements()
        g = self.pattern.block_gather(6)
        return g.matrix(Ke), g.matrix(Me)

    def constant_device(self):
        """(K, Ms) device BSR of :meth:`assemble_constant_device`, assembled on first use and kept (the
        device path's products and solves share them)."""
        if getattr(self, "_constant_device", None) is None:
            self._constant_device = self.assemble_constant_device()
        return self._constant_device

    @property
    def n_elements(self) -> int:
        return self.mesh.n_elements

    @property
    def panels(self):
        """The plates of this body (a wing's panels, fe/wing.py): this plate alone."""
        return [self]

    def gathers(self):
        """Per panel (one here): the position among the free dofs of each full dof (-1: held)."""
        g = np.full(self.n, -1, dtype=np.int64)
        g[self.free] = np.arange(self.free.size)
        return [g]

    @property
    def mass(self) -> float:
        """Plate mass [kg]."""
        return self.areal_mass * self.mesh.area

    def reduce(self, A):
        """Restrict a full-dof matrix to the free dofs."""
        return A[self.free][:, self.free]

    def _free_take(self):
        """(positions, indices, indptr): the free-dof matrix of any matrix on the element pattern
        (self.pattern) is ``csr((values[positions], indices, indptr))``, entry for entry what
        :meth:`reduce` gives (built once, by reducing a matrix whose values are their positions)."""
        if getattr(self, "_take", None) is None:
            pat = self.pattern
            marker = sp.csr_matrix((np.arange(1, pat.nnz + 1, dtype=float), pat.indices.copy(), pat.indptr.copy()),
                                   shape=(self.n, self.n))
            R = self.reduce(marker)
            self._take = (R.data.astype(np.int64) - 1, R.indices.copy(), R.indptr.copy())
        return self._take

    def geometric_stiffness(self, N, element_constant=False, free=False) -> sp.csr_matrix:
        """Kg for stress resultants N (device or host array (ne, nq, 3) [N/m]).  With
        ``element_constant`` (N the same at every point of an element, as membrane_resultants gives)
        each element is Nx G0 + Ny G1 + Nxy G2 from the three unit matrices, integrated once.
        ``free``: the free-dof matrix (``reduce(Kg)``, by one take of the assembled values instead
        of slicing the full matrix: 0.7 s a call at 580x290 on an H200 host)."""
        if not isinstance(N, wp.array):
            N = wp.array(np.ascontiguousarray(N, dtype=np.float64), dtype=wp.float64, device=self.device)
        if element_constant:
            if self._G is None:
                self._G = kp.geometric_units(self.qp, self.qw, self.props, self.device)
            kp.launch_geometric_constant(N, self._G, self._Kg, self.device)
        else:
            kp.launch_geometric(self.qp, self.qw, N, self.props, self._Kg, self.device)
        if free:
            pos, indices, indptr = self._free_take()
            with timed("assembly"):
                data = self.pattern.matrix_values(self._Kg).numpy()[pos]
            nf = self.free.size
            return sp.csr_matrix((data, indices.copy(), indptr.copy()), shape=(nf, nf))
        return self.pattern.matrix(self._Kg)

    def thermal_load(self, T: np.ndarray) -> np.ndarray:
        """Nodal load vector [N, N m] of the thermal resultants of the through-thickness fields T
        (nf per node: (T0, T1) of the linear model); also sets self.NT (ne, nq, 3) [N/m]."""
        self._T.assign(np.ascontiguousarray(T, dtype=np.float64))
        kp.launch_thermal_load(self.conn, self._T, self._tc, self.qp, self.qw, self.props, self._fT, self.NT,
                               self.device)
        return self.pattern.vector(self._fT)

    def thermal_load_device(self, T: wp.array) -> wp.array:
        """Device form of :meth:`thermal_load` for a device field array: the full-mesh load stays on
        the device (its values are refreshed by the next call)."""
        kp.launch_thermal_load(self.conn, T, self._tc, self.qp, self.qw, self.props, self._fT, self.NT, self.device)
        return self.pattern.vector_values(self._fT)

    def membrane_resultants(self, U: np.ndarray, thermal=True) -> wp.array:
        """N = A eps(u, v) - N_T at the points for nodal dofs U (full numbering); N_T from the last
        thermal_load() call when ``thermal`` (else zero)."""
        self._U.assign(np.ascontiguousarray(U, dtype=np.float64))
        NT = self.NT if thermal else wp.zeros_like(self.NT)
        kp.launch_membrane_resultants(self.conn, self._U, NT, self.qp, self.qw, self.props, self._N, self.device)
        return self._N

    def free_groups(self):
        """(bending, membrane) positions among the free dofs: w and its slopes (direction 2) and u, v.
        M and Kg of a flat plate do not couple the two groups, nor does K unless the laminate has
        B != 0 (``self.coupled``)."""
        dirs = self.direction[self.free]
        return np.flatnonzero(dirs == 2), np.flatnonzero(dirs != 2)

    def clamped_modes(self, count=6, solver="direct"):
        """Natural frequencies [Hz] and mode shapes (full numbering, M-orthonormal) of the plate clamped
        at its root, the ``count`` lowest.  ``solver="krylov"``: the multigrid LOBPCG on the plate's
        device (fe/eigen.py; each mode's largest entry positive), where the mesh has a coarser grid;
        else the direct solve below, with the reason kept in ``self.modes_fallback``.

        Without bending-membrane coupling (B = 0: symmetric stacks and isotropic plates; the mass
        keeps only pairs of one direction) the eigenproblem splits exactly: the bending block (w,
        w_x, w_y, w_xy) and the membrane block (u, v) are solved apart -- the bending factor is
        about half the cost of the coupled one -- and their lowest modes merged (a bending mode then
        has exactly no membrane part, so a membrane load has exactly no modal component).
        Membrane modes are computed only as far as they can fall among the lowest ``count``.  A
        laminate with B != 0 takes the coupled eigenproblem."""
        if solver == "krylov":
            from . import eigen
            self.modes_fallback = eigen.ineligible(self)
            if self.modes_fallback is None:
                lam, vec, self.modes_info = eigen.clamped_modes(self, count)
                full = np.zeros((self.n, lam.size))
                full[self.free] = vec
                return np.sqrt(np.maximum(lam, 0.0)) / (2 * np.pi), full
        K, M = self.reduce(self.K).tocsc(), self.reduce(self.M).tocsc()
        k = min(count, K.shape[0] - 2)
        b, m = self.free_groups()
        if self.coupled or K[b][:, m].count_nonzero() or M[b][:, m].count_nonzero():
            lam, vec = linalg.lowest_eigenpairs(K, M, k, dense=K.shape[0] <= 400)     # B != 0: coupled
        else:
            def lowest(Kb, Mb, count):
                return linalg.lowest_eigenpairs(Kb, Mb, count, dense=Kb.shape[0] <= 400)
            lam_b, vec_b = lowest(K[b][:, b], M[b][:, b], min(k, b.size - 2))
            j = min(k, 6, m.size - 2)
            lam_m, vec_m = lowest(K[m][:, m], M[m][:, m], j)
            if j < min(k, m.size - 2) and (lam_m[-1] < lam_b[-1] or lam_b.size + j < k):   # more may count
                lam_m, vec_m = lowest(K[m][:, m], M[m][:, m], min(k, m.size - 2))
            lam = np.concatenate([lam_b, lam_m])
            vec = np.zeros((K.shape[0], lam.size))
            vec[b, :lam_b.size] = vec_b
            vec[m, lam_b.size:] = vec_m
            o = np.argsort(lam, kind="stable")[:k]
            lam, vec = lam[o], vec[:, o]
        full = np.zeros((self.n, k))
        full[self.free] = vec
        return np.sqrt(np.maximum(lam, 0.0)) / (2 * np.pi), full


# ------------------------------------------------------------------ host-side BFS basis
def hermite_np(s, a, i, d):
    """Cubic Hermite function of node i (0: s = 0, 1: s = 1) at reference s in [0, 1], element
    size a [m]: its value (d = 0) or its slope dof (d = 1, scaled by a); the host twin of
    kernels/shape.hermite (the BFS bending basis is hermite(s) hermite(t))."""
    if i == 0:
        return 1 - 3 * s ** 2 + 2 * s ** 3 if d == 0 else a * (s - 2 * s ** 2 + s ** 3)
    return 3 * s ** 2 - 2 * s ** 3 if d == 0 else a * (s ** 3 - s ** 2)


def bfs_value(mesh, U, e, s, t):
    """w [m] at reference point (s, t) of element e from the full nodal dof vector U (6 per node:
    w, w_x, w_y, w_xy, u, v), by the Bogner-Fox-Schmit basis (the one host-side evaluation)."""
    corners = [(0, 0), (1, 0), (1, 1), (0, 1)]
    w = 0.0
    for k, node in enumerate(mesh.connectivity[e]):
        ix, iy = corners[k]
        for d in range(4):
            w += hermite_np(s, mesh.a, ix, d % 2) * hermite_np(t, mesh.b, iy, d // 2) * U[6 * node + d]
    return w
