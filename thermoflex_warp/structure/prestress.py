"""Thermal prestress of the reduced structure as one precomputed linear operator.

In the reduced model the thermal geometric stiffness is ``Kg_r(T) = Phi^T Kg(N(T)) Phi`` with
N the membrane resultants of the plate's thermal state (system.py): N = A eps(u) - N_T,
K_mm u = f_m(N_T), N_T = sum_a cN_a (T_a - T_ref u_a) over the through-thickness fields T_a
(laminate.StackThermal; cN_a = E alpha h / (1 - nu) (1, 1, 0) for T0 of an isotropic plate, and
zero for its T1).  Everything is linear in the nodal fields, so each entry is
``Kg_r[m, n] = sum_a sum_nodes H_a[mn, node] (T_a - T_ref u_a)``.

The resultants are evaluated at each element's centre and held constant over it (system.py,
kernels/plate.py): N_e = A eps_c(u) - Nbar_T,e, Nbar_T,e the element mean of N_T.  With
S_e,mn = sum_points w (G^m_x G^n_x, G^m_y G^n_y, G^m_x G^n_y + G^m_y G^n_x) over the element's
points (G^m the slope field of mode m, w the point weight), ``Kg_r[m, n] = sum_e N_e . S_e,mn``,
and by the symmetry of K_mm (the adjoint: u . g = f . z for K_mm u = f, K_mm z = g)

    sum_e N_e . S_e,mn = sum_points N_T . [w eps(z_mn) - w_ref S_e,mn],   K_mm z_mn = B_c^T A S_mn

(w_ref the reference-element weight of the point, B_c the centre strains, eps(z) = (z_u,x, z_v,y,
z_u,y + z_v,x)), so that H_a[mn] = I^T (cN_a . [w eps(z_mn) - w_ref S_mn]) with I the bilinear
interpolation to the points.
Building H takes one membrane solve per mode pair, N (N + 1) / 2 of them, once per mesh and basis:
on CUDA with the "krylov" solves by MG-PCG on the device (prestress_device.py), else by
multi-right-hand-side SuperLU.  Each step then costs one product H^T (T0 - T_ref) instead of a
membrane solve on the full mesh, a full-mesh Kg assembly and its projection (docs/structure.md).
"""
import functools

import numpy as np
import scipy.sparse as sp
import warp as wp

from ..kernels import plate as kp
from ..kernels import prestress as kps
from ..kernels import reduced as kr
from ..timing import timed


def point_operators(fe, st=None):
    """Sparse maps from full-mesh dof vectors to the points ``st`` of every element (default: the
    quadrature points), rows (element, point): (Dx, Dy) of the bending and membrane shape
    functions, the bilinear interpolation of nodal values (n_nodes columns)."""
    m = fe.mesh
    st = fe.quadrature[0] if st is None else np.atleast_2d(st)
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


class ModePairs:
    """Element sums of the mode-slope products of one plate's basis, by chunks of mode pairs:
    S_e,mn = sum over the element's points of w (G^m_x G^n_x, G^m_y G^n_y, G^m_x G^n_y + G^m_y G^n_x),
    so that for element-constant resultants N_e, Phi^T Kg(N) Phi [m, n] = sum_e N_e . S_e,mn."""

    def __init__(self, fe, Phi_free, chunk=None, device=False):
        self.fe = fe
        self.n_modes = Phi_free.shape[1]
        Phi = np.zeros((fe.n, self.n_modes))
        Phi[fe.free] = Phi_free
        self.Phi = Phi
        self.ne, (st, wq) = fe.mesh.n_elements, fe.quadrature
        self.nq = st.shape[0]
        self.wq, self.wq_ref = wq * fe.mesh.a * fe.mesh.b, np.asarray(wq, dtype=float)   # point weights [m^2], [-]
        self.direction = np.tile(np.arange(6), fe.mesh.n_nodes)
        N = self.n_modes
        self.pairs = [(i, j) for i in range(N) for j in range(i, N)]          # row-major upper triangle
        # rows m of the (m, n) pair table per pass: three (ne, rows, N) products of ~0.4 GB at most
        self.chunk = chunk or int(max(1, min(N, 5e7 // (self.ne * N))))
        #: the pair products on the Warp device (S_device, project_constant by a device reduction)
        self.device = bool(device)

    # the host path's point operators, point weights and modal slopes, made on first use
    _points = functools.cached_property(lambda self: point_operators(self.fe))
    Dx, Dy, I = (property(lambda self, k=k: self._points[k]) for k in range(3))
    w = functools.cached_property(lambda self: np.tile(self.wq, self.ne)[:, None])
    w_ref = functools.cached_property(lambda self: np.tile(self.wq_ref, self.ne)[:, None])

    @functools.cached_property
    def _slopes(self):
        bend = np.flatnonzero(self.direction < 4)
        return self.Dx[:, bend] @ self.Phi[bend], self.Dy[:, bend] @ self.Phi[bend]   # slopes at the points

    Gx, Gy = (property(lambda self, k=k: self._slopes[k]) for k in range(2))

    @functools.cached_property
    def S_device(self):
        """S (pairs, ne, 3) on the device (kernels/prestress.py): the slopes at the points from the modes
        and the element's shape table, then the point sums; no host point operators."""
        fe = self.fe
        dev = fe.device
        d = dict(dtype=wp.float64, device=dev)
        P = kp.point_shapes(wp.array(fe.quadrature[0], **d), fe.props, dev)          # (nq, 24, 3)
        with wp.ScopedDevice(dev):
            Gx = wp.empty((self.ne, self.nq, self.n_modes), **d)
            Gy = wp.empty((self.ne, self.nq, self.n_modes), **d)
            dofs = wp.array(fe.mesh.structural_element_dofs.astype(np.int32), dtype=wp.int32, device=dev)
            wp.launch(kps.point_slopes_kernel, dim=Gx.shape,
                      inputs=[wp.array(self.Phi, **d), dofs, wp.array(np.ascontiguousarray(P), **d), Gx, Gy])
            pm, pn = (wp.array(np.array([p[k] for p in self.pairs], dtype=np.int32), dtype=wp.int32) for k in (0, 1))
            S = wp.empty((len(self.pairs), self.ne, 3), **d)
            wp.launch(kps.pair_products_kernel, dim=(self.ne, len(self.pairs)),
                      inputs=[Gx, Gy, wp.array(self.wq, **d), pm, pn, S])
        return S

    def chunks(self):
        """Yields (first pair index, Sxx, Syy, Sxy), each (ne, pairs in the chunk): the pairs of a
        block of rows m (all n >= m), as batched per-element products over the points."""
        ne, nq, N = self.ne, self.nq, self.n_modes
        Gx, Gy = self.Gx.reshape(ne, nq, N), self.Gy.reshape(ne, nq, N)
        w = self.w.reshape(ne, nq, 1)
        rows, cols = np.triu_indices(N)                                   # pair order
        for i0 in range(0, N, self.chunk):
            i1 = min(N, i0 + self.chunk)
            keep = (rows >= i0) & (rows < i1)
            r, c = rows[keep] - i0, cols[keep]
            wgx, wgy = w * Gx[:, :, i0:i1], w * Gy[:, :, i0:i1]
            Sxx = np.einsum("eqm,eqn->emn", wgx, Gx, optimize=True)[:, r, c]
            Syy = np.einsum("eqm,eqn->emn", wgy, Gy, optimize=True)[:, r, c]
            Sxy = (np.einsum("eqm,eqn->emn", wgx, Gy, optimize=True)
                   + np.einsum("eqm,eqn->emn", wgy, Gx, optimize=True))[:, r, c]
            yield i0 * N - i0 * (i0 - 1) // 2, Sxx, Syy, Sxy

    def unpack(self, y):
        """Symmetric (N, N) matrix from its upper-triangle entries in pair order."""
        iu = np.array(self.pairs)
        K = np.zeros((self.n_modes, self.n_modes))
        K[iu[:, 0], iu[:, 1]] = y
        K[iu[:, 1], iu[:, 0]] = y
        return K

    def project_constant(self, N_elements):
        """Phi^T Kg(N) Phi for each element-constant resultant field in N_elements (k, ne, 3): on the
        device (``device``) as one Gram product of the (k, ne 3) fields with S (pairs, ne 3)
        (fe/blocks.DeviceBlocks: chunked sums in a fixed order), else by the host chunks."""
        Ns = np.asarray(N_elements).reshape(len(N_elements), -1)                # (k, ne*3)
        if self.device:
            from ..fe.blocks import DeviceBlocks
            ops = DeviceBlocks(self.fe.device)
            S = self.S_device
            out = ops.gram(wp.array(np.ascontiguousarray(Ns), dtype=wp.float64, device=self.fe.device),
                           S.reshape((S.shape[0], S.shape[1] * 3)))
            return [self.unpack(y) for y in out]
        out = np.zeros((Ns.shape[0], len(self.pairs)))
        for lo, Sxx, Syy, Sxy in self.chunks():
            S = np.stack([Sxx, Syy, Sxy], axis=1).reshape(3 * self.ne, -1)       # (ne*3, chunk)
            out[:, lo:lo + S.shape[1]] = Ns @ S
        return [self.unpack(y) for y in out]


class ReducedThermalPrestress:
    """H (N (N + 1) / 2, n_nodes) for one plate's basis Phi (free dofs) and membrane factor."""

    def __init__(self, stiffening, body, chunk=None, pairs=None):
        fe = stiffening.body.fe
        self.fe, self.n_modes = fe, body.nf
        mp = pairs or ModePairs(fe, body.Phi, chunk)
        stack = fe.stack
        #: the through-thickness fields whose resultants load the membrane (T0 alone for a symmetric stack)
        self.fields = [a for a in range(stack.nf) if np.any(stack.thermal_N[a] != 0.0)]
        self.pairs = mp.pairs
        with timed("setup_prestress"):
            H, H_dev = self._build(stiffening, mp)
        self.H = H                                                              # (fields, pairs, n_nodes)
        self._unpack_pairs = mp.unpack
        self.nf = stack.nf
        self.offsets = [float(stack.T_ref * stack.uniform[a]) for a in self.fields]
        dev = fe.device
        self._H = H_dev or [wp.array(Hk, dtype=wp.float64, device=dev) for Hk in H]     # built there: kept
        self._projector = kr.Projector(H.shape[1], H.shape[2], dev)

    def _build(self, stiffening, mp):
        """(H, its device arrays or None): on the device where the stiffening sends its many-column
        membrane work there, else (or where that fails) on the host."""
        stack = self.fe.stack
        H, H_dev = None, None
        #: how H was built: "device" (prestress_device.py, MG-PCG membrane solves) or "host" (SuperLU)
        self.built_on, self.membrane_iterations = "host", None
        if stiffening.columns_on_device():
            from .prestress_device import build_H
            try:
                H, H_dev, self.membrane_iterations = build_H(stiffening, mp, self.fields, stack.thermal_N,
                                                             stiffening.rtol)
                self.built_on = "device"
            except RuntimeError as err:
                import warnings
                warnings.warn(f"{err}: the prestress operator is built on the host (SuperLU)")
                stiffening.multigrid = None           # as solve_membrane does after a failed solve
        if H is None:
            H = self._host_H(stiffening, mp)
        return H, H_dev

    def _host_H(self, stiffening, mp):
        """H on the host: sparse point operators, the membrane solves by solve_membrane_columns."""
        fe = self.fe
        Dxc, Dyc, _ = point_operators(fe, [[0.5, 0.5]])                      # centre strains
        direction = mp.direction
        mem_full = fe.free[stiffening.mem]                                     # free membrane dofs, full numbering
        is_u = direction[mem_full] == 4                                        # u or v, in the factor's order
        mu, mv = mem_full[is_u], mem_full[~is_u]
        Dxu, Dyu = mp.Dx[:, mu], mp.Dy[:, mu]                                  # eps(z) at the points
        Dxv, Dyv = mp.Dx[:, mv], mp.Dy[:, mv]
        DxcuT, DycuT = Dxc[:, mu].T.tocsr(), Dyc[:, mu].T.tocsr()
        DxcvT, DycvT = Dxc[:, mv].T.tocsr(), Dyc[:, mv].T.tocsr()
        A = np.asarray(fe.section.A, dtype=float)
        cN = fe.stack.thermal_N
        H = np.zeros((len(self.fields), len(self.pairs), fe.mesh.n_nodes))
        IT = mp.I.T.tocsr()
        for lo, Sxx, Syy, Sxy in mp.chunks():
            sx = A[0, 0] * Sxx + A[0, 1] * Syy + A[0, 2] * Sxy
            sy = A[1, 0] * Sxx + A[1, 1] * Syy + A[1, 2] * Sxy
            sxy = A[2, 0] * Sxx + A[2, 1] * Syy + A[2, 2] * Sxy
            g = np.empty((mem_full.size, Sxx.shape[1]))
            g[is_u] = DxcuT @ sx + DycuT @ sxy
            g[~is_u] = DycvT @ sy + DxcvT @ sxy
            z = stiffening.solve_membrane_columns(g)
            zu, zv = z[is_u], z[~is_u]
            P = [mp.w * (Dxu @ zu) - mp.w_ref * np.repeat(Sxx, mp.nq, axis=0),
                 mp.w * (Dyv @ zv) - mp.w_ref * np.repeat(Syy, mp.nq, axis=0),
                 mp.w * (Dyu @ zu + Dxv @ zv) - mp.w_ref * np.repeat(Sxy, mp.nq, axis=0)]
            for k, a in enumerate(self.fields):
                H[k, lo:lo + Sxx.shape[1]] = (IT @ sum(cN[a, c] * P[c] for c in range(3) if cN[a, c] != 0.0)).T
        return H

    def _unpack(self, y):
        return sp.csr_matrix(self._unpack_pairs(y))

    def matrix(self, T):
        """Kg_r for the plate's thermal dof vector T (nf fields per node): a host array, or a device
        array (then only the N (N + 1) / 2 entries per field cross to the host)."""
        y = np.zeros(self.H.shape[1])
        for Hk, Hdev, a, off in zip(self.H, self._H, self.fields, self.offsets):
            if isinstance(T, wp.array):
                Ta = T if a == 0 else T[a:]
                y += self._projector(Hdev, Ta, offset=off, x_stride=self.nf).numpy()
            else:
                y += Hk @ (np.asarray(T)[a::self.nf] - off)
        return self._unpack(y)
