"""Thermal prestress of the reduced structure as one precomputed linear operator.

In the reduced model the thermal geometric stiffness is ``Kg_r(T) = Phi^T Kg(N(T)) Phi`` with
N the membrane resultants of the plate's thermal state (structure.py): N = A eps(u) - N_T (1, 1, 0),
K_mm u = f_m(N_T), N_T = c (T0 - T_ref), c = E alpha h / (1 - nu).  Everything is linear in the
nodal mean temperatures T0, so each entry is ``Kg_r[m, n] = sum_nodes H[node, mn] (T0 - T_ref)``.

The resultants are evaluated at each element's centre and held constant over it (structure.py,
kernels/plate.py): N_e = A eps_c(u) - Nbar_T,e (1, 1, 0), Nbar_T,e the element mean of N_T.  With
S_e,mn = sum_points w (G^m_x G^n_x, G^m_y G^n_y, G^m_x G^n_y + G^m_y G^n_x) over the element's
points (G^m the slope field of mode m, w the point weight), ``Kg_r[m, n] = sum_e N_e . S_e,mn``,
and by the symmetry of K_mm (the adjoint: u . g = f . z for K_mm u = f, K_mm z = g)

    sum_e N_e . S_e,mn = sum_points N_T [w div z_mn - w_ref (S_e,xx + S_e,yy)],   K_mm z_mn = B_c^T A S_mn

(w_ref the reference-element weight of the point, B_c the centre strains), so that
H[:, mn] = c I^T [w div z_mn - w_ref (S_xx + S_yy)] with I the bilinear interpolation to the points.
Building H takes one membrane solve per mode pair, N (N + 1) / 2 of them (multi-right-hand-side
SuperLU, once per mesh and basis); each step then costs one product H^T (T0 - T_ref) instead of a
membrane solve on the full mesh, a full-mesh Kg assembly and its projection (docs/structure.md).
"""
import numpy as np
import scipy.sparse as sp
import warp as wp

from .kernels import plate as kp
from .kernels import reduced as kr


def point_operators(fe, st=None):
    """Sparse maps from full-mesh dof vectors to the points ``st`` of every element (default: the
    quadrature points), rows (element, point): (Dx, Dy) of the bending and membrane shape
    functions, the bilinear interpolation of nodal values (n_nodes columns)."""
    m = fe.mesh
    st = m.quadrature[0] if st is None else np.atleast_2d(st)
    P = kp.point_shapes(wp.array(st, dtype=wp.float64, device=fe.device), fe.props, fe.device)   # (nq, 24, 3)
    nq, ne = st.shape[0], m.n_elements
    dofs = m.structural_element_dofs                         # (ne, 24)
    rows = np.repeat(np.arange(ne * nq), 24)
    cols = np.repeat(dofs, nq, axis=0).ravel()
    shape = (ne * nq, fe.n)
    Dx = sp.csr_matrix((np.tile(P[:, :, 1].ravel(), ne), (rows, cols)), shape=shape)
    Dy = sp.csr_matrix((np.tile(P[:, :, 2].ravel(), ne), (rows, cols)), shape=shape)
    corner_v = P[:, 4::6, 0]                                 # bilinear values of the 4 corners (u dofs)
    I = sp.csr_matrix((np.tile(corner_v.ravel(), ne), (np.repeat(np.arange(ne * nq), 4),
                                                       np.repeat(m.connectivity, nq, axis=0).ravel())),
                      shape=(ne * nq, m.n_nodes))
    return Dx, Dy, I


class ReducedThermalPrestress:
    """H (n_nodes, N (N + 1) / 2) for one plate's basis Phi (free dofs) and membrane factor."""

    def __init__(self, stiffening, body, chunk=None):
        fe = stiffening.body.fe
        self.fe, self.n_modes = fe, body.nf
        Phi = np.zeros((fe.n, body.nf))
        Phi[fe.free] = body.Phi
        Dx, Dy, I = point_operators(fe)
        Dxc, Dyc, _ = point_operators(fe, [[0.5, 0.5]])                      # centre strains
        ne, (st, wq) = fe.mesh.n_elements, fe.mesh.quadrature
        nq = st.shape[0]
        w = np.tile(wq * fe.mesh.a * fe.mesh.b, ne)                           # point weights [m^2]
        w_ref = np.tile(wq, ne)
        direction = np.tile(np.arange(6), fe.mesh.n_nodes)
        bend = np.flatnonzero(direction < 4)
        Gx, Gy = Dx[:, bend] @ Phi[bend], Dy[:, bend] @ Phi[bend]              # mode slopes at the points
        mem_full = fe.free[stiffening.mem]                                     # free membrane dofs, full numbering
        is_u = direction[mem_full] == 4                                        # u or v, in the factor's order
        mu, mv = mem_full[is_u], mem_full[~is_u]
        Dxu, Dyv = Dx[:, mu], Dy[:, mv]                                        # div z = z_u,x + z_v,y at the points
        DxcuT, DycuT = Dxc[:, mu].T.tocsr(), Dyc[:, mu].T.tocsr()
        DxcvT, DycvT = Dxc[:, mv].T.tocsr(), Dyc[:, mv].T.tocsr()
        E, nu, h = fe.E, fe.nu, fe.h
        A11, A12, A33 = E * h / (1 - nu ** 2), E * h * nu / (1 - nu ** 2), E * h / (2 * (1 + nu))
        c = E * fe.alpha * h / (1 - nu)
        N = body.nf
        self.pairs = [(i, j) for i in range(N) for j in range(i, N)]
        if chunk is None:                     # mode pairs per pass: ~10 point arrays of 0.4 GB at most
            chunk = int(max(1, min(64, 5e7 // (ne * nq))))
        H = np.zeros((len(self.pairs), fe.mesh.n_nodes))
        IT = I.T.tocsr()
        wc, wr = w[:, None], w_ref[:, None]

        def element_sum(x):                                                   # (ne nq, k) -> (ne, k)
            return x.reshape(ne, nq, -1).sum(axis=1)

        for lo in range(0, len(self.pairs), chunk):
            pr = np.array(self.pairs[lo:lo + chunk])
            a, b = pr[:, 0], pr[:, 1]
            gxa, gxb, gya, gyb = Gx[:, a], Gx[:, b], Gy[:, a], Gy[:, b]
            Sxx = element_sum(wc * gxa * gxb)
            Syy = element_sum(wc * gya * gyb)
            Sxy = element_sum(wc * (gxa * gyb + gya * gxb))
            sx, sy, sxy = A11 * Sxx + A12 * Syy, A12 * Sxx + A11 * Syy, A33 * Sxy
            g = np.empty((mem_full.size, len(pr)))
            g[is_u] = DxcuT @ sx + DycuT @ sxy
            g[~is_u] = DycvT @ sy + DxcvT @ sxy
            z = stiffening.lu.solve(g)
            div = Dxu @ z[is_u] + Dyv @ z[~is_u]
            trace = np.repeat(Sxx + Syy, nq, axis=0)
            H[lo:lo + len(pr)] = (IT @ (c * (wc * div - wr * trace))).T
        self.H = H                                                              # (pairs, n_nodes)
        self.T_ref = float(fe.props.T_ref)
        dev = fe.device
        self._H = wp.array(H, dtype=wp.float64, device=dev)
        self._partial = wp.zeros((H.shape[0], int(min(1024, H.shape[1]))), dtype=wp.float64, device=dev)
        self._y = wp.zeros(H.shape[0], dtype=wp.float64, device=dev)
        iu = np.array(self.pairs)
        self._iu = (iu[:, 0], iu[:, 1])

    def _unpack(self, y):
        K = np.zeros((self.n_modes, self.n_modes))
        K[self._iu] = y
        K[self._iu[1], self._iu[0]] = y
        return sp.csr_matrix(K)

    def matrix(self, T):
        """Kg_r for the plate's (T0, T1) dof vector T: a host array, or a device array (then only the
        N (N + 1) / 2 entries cross to the host)."""
        if isinstance(T, wp.array):
            y = kr.project(self._H, T, self._partial, self._y, self.fe.device, offset=self.T_ref, x_stride=2)
            return self._unpack(y.numpy())
        return self._unpack(self.H @ (np.asarray(T)[0::2] - self.T_ref))
