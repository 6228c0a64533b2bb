"""The reduced thermal-prestress operator H built on the Warp device (issue 18 item 3: the reduced
setup's large host work).  Equations: structure/prestress.py's docstring; this is the same H,

    S_e,p = sum_q w_q (G^m_x G^n_x, G^m_y G^n_y, G^m_x G^n_y + G^m_y G^n_x)     (element, pair p = (m, n))
    K_mm z_p = g_p = B_c^T A S_p                                                (one membrane solve a pair)
    H_a[p] = I^T (cN_a . [w eps(z_p) - w_ref S_p])                              (per through-thickness field a)

with every array on the device: the pair products and the element loads by kernels
(kernels/prestress.py), the solves by MG-PCG on the membrane hierarchy of the stiffening
(stiffening.membrane_multigrid, blockdiag(I, K_mm) in the nodal layout), and the element sums
gathered per node in a fixed order.  Only H comes back, once.  The host build took 65 s of the
580x290 reduced setup (a SuperLU factor of K_mm, its 210-column solve and sparse products over
(ne nq) x pairs dense blocks of several GB); see docs/performance.md.

Applies where the stiffening sends its many-column membrane work to the device
(PlateStiffening.columns_on_device: a membrane multigrid, the "krylov" solves of plates clamped to
the hub, on CUDA; on the CPU SuperLU is the faster); a membrane solve that does not reach its
tolerance raises, and prestress.py then builds H on the host.
"""
import numpy as np
import warp as wp

from ..fe import multigrid_block as mb
from ..kernels import plate as kp
from ..kernels import prestress as kps

#: membrane right-hand sides solved together (one block V-cycle; ~12 (n_nodes, BLOCK) vec6d work blocks:
#: 3 GB at 580x290)
BLOCK = 32


def node_rows(mesh) -> np.ndarray:
    """(n_nodes, 4) int32: the (4 element + corner) rows of each node's elements, ascending, -1 padded."""
    conn = mesh.connectivity
    rows = np.arange(conn.size, dtype=np.int64)
    nodes = conn.ravel()
    order = np.argsort(nodes, kind="stable")             # by node, then by row (element, corner)
    counts = np.bincount(nodes, minlength=mesh.n_nodes)
    adj = -np.ones((mesh.n_nodes, 4), dtype=np.int32)
    slot = np.arange(conn.size) - np.repeat(np.cumsum(counts) - counts, counts)
    adj[nodes[order], slot] = rows[order]
    return adj


def _corner_table(fe, st):
    """(len(st), 4, 3): the bilinear corner functions (u dofs) and their x-, y-derivatives at st."""
    P = kp.point_shapes(wp.array(np.atleast_2d(st), dtype=wp.float64, device=fe.device), fe.props, fe.device)
    return np.ascontiguousarray(P[:, 4::6, :])


def build_H(stiffening, mp, fields, cN, rtol, maxiter=1000):
    """H (len(fields), pairs, n_nodes) on the host and per field on the device, built on the device
    (module docstring) from the
    plate's ModePairs ``mp`` (its device pair products S, weights, pair order) and the stiffening's membrane
    multigrid.  Returns (H, its device arrays, the MG-PCG iterations of each pair)."""
    from ..fe import multigrid as mg
    fe = stiffening.body.fe
    dev = fe.device
    mesh = fe.mesh
    ne, nn = mp.ne, mesh.n_nodes
    npair = len(mp.pairs)
    fixed = mg.fixed_mask(mesh, fe.root_inplane)
    d = dict(dtype=wp.float64, device=dev)
    centre = _corner_table(fe, [[0.5, 0.5]])[0]
    with wp.ScopedDevice(dev):
        w = wp.array(np.ascontiguousarray(mp.wq), **d)
        w_ref = wp.array(np.ascontiguousarray(mp.wq_ref), **d)
        S = mp.S_device                                     # (pairs, ne, 3)
        adj = wp.array(node_rows(mesh), dtype=wp.int32, device=dev)
        A = wp.mat33d(*np.asarray(fe.section.A, dtype=float).ravel())
        gu_e, gv_e = wp.empty((4 * ne, npair), **d), wp.empty((4 * ne, npair), **d)
        wp.launch(kps.membrane_load_kernel, dim=(ne, npair),
                  inputs=[S, A, wp.array(centre[:, 1].copy(), **d), wp.array(centre[:, 2].copy(), **d), gu_e, gv_e])
        gu, gv = wp.empty((npair, nn), **d), wp.empty((npair, nn), **d)
        for src, out in ((gu_e, gu), (gv_e, gv)):
            wp.launch(kps.gather_nodes_kernel, dim=(npair, nn), inputs=[src, adj, out])
        del gu_e, gv_e
        keep_u = wp.array((~fixed[:, 4]).astype(float), **d)
        keep_v = wp.array((~fixed[:, 5]).astype(float), **d)
        # the membrane solves BLOCK pairs at a time (fe/multigrid_block.py: one V-cycle for all of them)
        k = int(max(1, min(BLOCK, npair)))
        cyc = mb.BlockCycle(stiffening.multigrid, k)
        B, X = wp.zeros((nn, k), dtype=kps.vec6d), wp.zeros((nn, k), dtype=kps.vec6d)
        Z = wp.empty((npair, nn, 2), **d)
        iterations = np.zeros(npair, dtype=int)
        for p0 in range(0, npair, k):
            wp.launch(kps.membrane_rhs_block_kernel, dim=(nn, k), inputs=[gu, gv, p0, keep_u, keep_v, B])
            X.zero_()
            its, res = mb.block_pcg(cyc, B, X, rtol, maxiter)
            m = min(k, npair - p0)
            bad = np.flatnonzero(~(res[:m] <= rtol))
            if bad.size:
                p = p0 + int(bad[0])
                raise RuntimeError(f"membrane MG-PCG of mode pair {p} stopped at a relative residual "
                                   f"{res[bad[0]]:.1e} after {its[bad[0]]} iterations")
            iterations[p0:p0 + m] = its[:m]
            wp.launch(kps.store_membrane_block_kernel, dim=(nn, k), inputs=[X, p0, Z])
        del gu, gv, B, X, cyc
        shp = wp.array(_corner_table(fe, fe.quadrature[0]), **d)
        cNd = wp.array(np.ascontiguousarray(np.asarray(cN, dtype=float)[fields]), **d)
        he = wp.empty((len(fields), 4 * ne, npair), **d)
        conn = wp.array(mesh.connectivity, dtype=wp.int32, device=dev)
        wp.launch(kps.prestress_element_kernel, dim=(ne, npair), inputs=[conn, Z, S, shp, w, w_ref, cNd, he])
        Hd = [wp.empty((npair, nn), **d) for _ in fields]
        for k, out in enumerate(Hd):
            wp.launch(kps.gather_nodes_kernel, dim=(npair, nn), inputs=[he[k], adj, out])
        H = np.stack([out.numpy() for out in Hd])
    return H, Hd, iterations
