"""The full model's Newton products on the device (structure/device_products.py, issue 18 item 4).

Reference: the host path ("direct") of the same structure, whose S_ij = mask_i Ms mask_j, M, D and K
are SciPy CSR matrices.  The device path forms S_ij x as mask_i (Ms (mask_j x)) by a BSR product:
the same products, summed in another order (BSR blocks against CSR rows), so each entry of a product
differs by at most n_row eps (|A| |x|) with n_row <= 9 * 6 = 54 nonzeros a row (9 node blocks of 6
dofs); the tests allow 64 eps (|A| |x|) entry by entry.
"""
import numpy as np
import pytest

from thermoflex_warp import load_case
from thermoflex_warp.model import build_model
from thermoflex_warp.structure.device_products import DeviceMass

EPS = np.finfo(float).eps


def _structures(two):
    case = load_case("aluminium-plate").override({"plate.0.mesh": [8, 4], "damping.rayleigh_mass": 0.02,
                                                  "damping.rayleigh_stiffness": 1e-4})
    if two:
        p0 = case.to_dict()["plate"][0]
        case = case.override({"plate": [p0, dict(p0, root=[-0.6, 0.0, 0.0], span_axis=[-1.0, 0.0, 0.0],
                                                 length=1.5)]})
    return [build_model(case.override({"solver.linear_solver": s}), kind="mechanical-only").structure
            for s in ("direct", "krylov")]


def _close(got, ref, bound):
    assert np.all(np.abs(got - ref) <= 64 * EPS * bound), np.abs(got - ref).max()


@pytest.mark.parametrize("two", [False, True])
def test_products_equal_the_host_matrices(two):
    """B(q) (B0 + S_ij q), the second moment's q^T S_ij q, the Coriolis force 2 sum_ij skew(wP)_ij S_ij q',
    M a, and the elastic forces -(D q' + K q + ...) of a plate (two plates: their own axes) against the
    host CSR products."""
    host, dev = _structures(two)
    assert not host.on_device and dev.on_device and isinstance(dev.mass_operator, DeviceMass)
    rng = np.random.default_rng(11)
    q, qd, a = (rng.standard_normal(host.nf) for _ in range(3))
    w = np.array([0.2, -0.1, 0.3])
    for bh, bd, qp, qdp in zip(host.bodies, dev.bodies, host.split(q), host.split(qd)):
        Ms = abs(bh.fe.reduce(bh.fe.Ms))
        bound = Ms @ np.abs(qp)
        Bh, Bd = bh.B(qp), bd.B(qp)
        assert np.abs(Bh - bh.B0).max() > 1e-3 * np.abs(Bh).max()              # S q matters here
        Bfull = np.asarray(Bd)                    # the compact rows (DirectionalB) as the (3, 3, nf) array
        off = np.broadcast_to(bd.products.masks[:, None, :] == 0.0, Bh.shape)   # rows i other than the dof's direction
        assert Bfull.shape == Bh.shape and np.all(Bfull[off] == 0.0) and np.all(Bh[off] == 0.0)
        for i in range(3):
            for j in range(3):
                _close(Bfull[i, j], Bh[i, j], bound)
        # the compact consumers against the full array's sums: each B entry within 64 eps Ms|q| (above),
        # then 3 terms a row (centrifugal, curl) or nf terms (moments) summed in another order
        Bmax = np.abs(Bh).max(axis=(0, 1))
        wmax = np.abs(w).max()
        _close(bd.centrifugal(w, Bd), bh.centrifugal(w, Bh), 3 * wmax * wmax * 3 * (bound + Bmax))
        _close(bd.rotation_coupling(Bd), bh.rotation_coupling(Bh), 3 * (2 * bound + Bmax))
        bg = (64 + qp.size) * EPS * 12 * wmax * ((bound + Bmax) @ np.abs(qdp))
        assert np.all(np.abs(bd.gyroscopic_moment(w, qdp, Bd) - bh.gyroscopic_moment(w, qdp, Bh)) <= bg)
        _close(bd.coriolis(w, qdp), bh.coriolis(w, qdp), 2 * np.abs(w).max() * 3 * (Ms @ np.abs(qdp)))
        # the second moment's Q_ij = q^T S_ij q: (mask_i q) . P_j on the device path; each S_ij q entry within
        # 64 eps Ms|q| (above), and the outer sum of nf terms reordered: (64 + nf) eps |q|^T Ms |q|
        bq = (64 + qp.size) * EPS * (np.abs(qp) @ (Ms @ np.abs(qp)))
        assert np.all(np.abs(bd.second_moment_P(qp, Bd) - bh.second_moment_P(qp, Bh)) <= bq)
    _close(dev.mass_operator @ a, host.M_ff @ a, abs(host.M_ff) @ np.abs(a))
    Bs_h, Bs_d = host.state_terms(q)[0], dev.state_terms(q)[0]
    fh, fd = host.elastic_forces(w, q, qd, Bs_h), dev.elastic_forces(w, q, qd, Bs_d)
    scale = abs(host.K_ff) @ np.abs(q) + abs(host.D_ff) @ np.abs(qd) + 10 * abs(host.M_ff) @ (np.abs(q) + np.abs(qd))
    _close(fd, fh, scale)


def test_kept_products_are_those_of_the_vector():
    """A plate keeps its last few directional products: a product of a new vector is its own (a kept
    one is returned only for an equal vector)."""
    host, dev = _structures(False)
    p = dev.bodies[0].products
    rng = np.random.default_rng(2)
    xs = [rng.standard_normal(host.nf) for _ in range(6)]
    ref = [host.M_ff @ x for x in xs]
    for _ in range(2):
        for x, r in zip(xs, ref):
            _close(p.mass(x), r, abs(host.M_ff) @ np.abs(x))
    y = xs[0].copy()
    y[3] += 1.0
    _close(p.mass(y), host.M_ff @ y, abs(host.M_ff) @ np.abs(y))
    x = xs[1]                               # a kept vector changed in place: its new product, not the kept one
    x[5] -= 2.0
    _close(p.mass(x), host.M_ff @ x, abs(host.M_ff) @ np.abs(x))
    assert np.abs(host.M_ff @ x - ref[1]).max() > 1e-6 * np.abs(ref[1]).max()


def test_the_device_path_follows_the_krylov_backend():
    """Structure.on_device only where the structure-Krylov solves apply (solvers/structural_krylov.
    ineligible): a krylov case whose mesh has no coarser grid (4x2) keeps the host matrices, as do
    "direct", the reduced model and a hinged wing."""
    from thermoflex_warp.solvers import structural_krylov as sk
    base = load_case("aluminium-plate")
    for over in ({"plate.0.mesh": [4, 2]}, {"plate.0.mesh": [8, 4], "structure.modes": 3}):
        st = build_model(base.override({**over, "solver.linear_solver": "krylov"}), kind="mechanical-only").structure
        assert sk.ineligible(st) is not None and not st.on_device and not st.kg_resultants
    wing = build_model(load_case("two-wing-satellite").override({"solver.linear_solver": "krylov"}),
                       kind="mechanical-only").structure
    assert not wing.on_device
    st = build_model(base.override({"plate.0.mesh": [8, 4], "solver.linear_solver": "krylov"}),
                     kind="mechanical-only").structure
    assert sk.ineligible(st) is None and st.on_device and st.kg_resultants


def test_free_map_scatters_and_gathers_exactly(device):
    """fe/device_matrices.FreeMap: a free-dof vector into a nodal vector (zero at the held dofs) and a
    nodal vector's free entries back, exactly (copies, no arithmetic), reusing its output vector."""
    import warp as wp
    from thermoflex_warp.fe.device_matrices import FreeMap
    from thermoflex_warp.kernels.multigrid import vec6d
    host, _ = _structures(False)
    fe = host.bodies[0].fe
    m = FreeMap(fe.free, fe.mesh.n_nodes, device)
    rng = np.random.default_rng(3)
    x = rng.standard_normal(fe.free.size)
    full = np.zeros(fe.n)
    full[fe.free] = x
    out = wp.array(np.full((fe.mesh.n_nodes, 6), 7.0), dtype=vec6d, device=device)   # stale values: zeroed
    assert np.array_equal(m.to_nodal(x, out).numpy().ravel(), full)
    assert np.array_equal(m.to_nodal(x).numpy().ravel(), full)
    y = rng.standard_normal((fe.mesh.n_nodes, 6))
    assert np.array_equal(m.from_nodal(wp.array(y, dtype=vec6d, device=device)), y.ravel()[fe.free])
