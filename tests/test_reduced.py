"""Reduced-order structure ([structure] modes = N): converges to the full model as modes are added
(DESIGN.md section 2, 'Reduced order')."""
import numpy as np

from thermoflex_warp import load_case
from thermoflex_warp.analysis.modes import free_floating_frequencies
from thermoflex_warp.simulation import Simulation
from thermoflex_warp.structure.system import Structure

BASE = {"plate.0.mesh": [6, 3], "attitude.angular_velocity": [0.0, 0.02, 0.01]}


def test_free_floating_frequencies_converge_with_modes():
    """Ritz projection on the clamped modes: the free-floating frequencies approach the full model's from
    above (Rayleigh-Ritz upper bounds) and the error falls as modes are added."""
    case = load_case("aluminium-plate").override(BASE)
    full = free_floating_frequencies(Structure(case), 3)
    errs = []
    for n in (3, 6, 12):
        red = free_floating_frequencies(Structure(case.override({"structure.modes": n})), 3)
        assert red.size >= 1 and np.all(red >= full[:red.size] * (1 - 1e-9))   # upper bounds, to eigensolver round-off
        errs.append((red[0] - full[0]) / full[0])
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-6


def test_transient_converges_to_the_full_model():
    """A coupled free-floating run through the eclipse exit: the tip deflection of the reduced model
    approaches the full model's as modes are added (monotone, below 1 % at 24 modes); the thermal
    fields stay on the full mesh in both."""
    case = load_case("aluminium-plate").override(BASE)
    ref = Simulation(case).run(t_end=8.0, progress=False)
    scale = np.max(np.abs(ref["tip_deflection"]))
    errs = []
    for n in (2, 6, 24):
        r = Simulation(case.override({"structure.modes": n})).run(t_end=8.0, progress=False)
        errs.append(np.max(np.abs(r["tip_deflection"] - ref["tip_deflection"])) / scale)
        assert r["tip_temperature_mean"].shape == ref["tip_temperature_mean"].shape
    assert errs[0] > errs[1] > errs[2] and errs[2] < 0.01, errs


def _random_temperatures(mesh, seed=1):
    rng = np.random.default_rng(seed)
    T = np.zeros(mesh.n_thermal_dofs)
    T[0::2] = 290.0 + 30.0 * rng.random(mesh.n_nodes)      # non-uniform T0: real membrane stresses
    T[1::2] = rng.normal(0.0, 20.0, mesh.n_nodes)
    return T


def test_precomputed_thermal_prestress_equals_the_projected_one(device):
    """structure/prestress.py: Kg_r(T) = H^T (T0 - T_ref) (adjoint form, one membrane solve per mode pair) equals
    Phi^T Kg(N(T)) Phi with N from a membrane solve of this T (structure/system.py), for T on the host and on
    the device.  Both are exact for the discretisation, so they agree to the round-off of the membrane
    solves: 1e-9 of the largest entry (condition number of K_mm ~ 1e4 here times 1e-16, with margin)."""
    import warp as wp
    case = load_case("aluminium-plate").override({"plate.0.mesh": [10, 5], "structure.modes": 6})
    st = Structure(case, device)
    stiff, mesh = st.stiff[0], st.meshes[0]
    T = _random_temperatures(mesh)
    ref = stiff.thermal(T).toarray()
    assert np.abs(ref).max() > 1.0                          # the field does stress the plate
    for Tin in (T, wp.array(T, dtype=wp.float64, device=device)):
        fast = stiff.thermal_fast(Tin).toarray()
        assert np.abs(fast - ref).max() <= 1e-9 * np.abs(ref).max()
    # uniform T0 with the sliding root: free expansion, no prestress (docs/structure.md)
    Tu = np.zeros(mesh.n_thermal_dofs)
    Tu[0::2] = 350.0
    assert np.abs(stiff.thermal_fast(Tu).toarray()).max() <= 1e-9 * np.abs(ref).max()


def test_device_projection_and_slopes_match_host(device):
    """kernels/reduced.py: Phi^T f and the expanded slope field on the device equal the host products
    (same terms, a fixed summation order; round-off 1e-12 of the largest term)."""
    import warp as wp
    case = load_case("aluminium-plate").override({"plate.0.mesh": [10, 5], "structure.modes": 8})
    st = Structure(case, device)
    b = st.bodies[0]
    fe = b.fe
    f = np.random.default_rng(2).normal(size=fe.n)
    f_dev = wp.array(f, dtype=wp.float64, device=device)
    host = b.project(f[fe.free])
    assert np.abs(b.project_device(f_dev) - host).max() <= 1e-12 * np.abs(b.Phi).max() * np.abs(f).sum()
    q = np.linspace(-1.0, 1.0, b.nf)
    out = wp.zeros((fe.mesh.n_nodes, 4), dtype=wp.float64, device=device)
    np.testing.assert_allclose(b.slopes_device(q, out).numpy(), b.nodal(q)[:, :4], rtol=0, atol=1e-12 * np.abs(b.Phi).max())


def test_reduced_unit_geometric_stiffness_equals_the_projected_full_one():
    """ReducedStiffening.unit contracts the element-constant unit-load resultants with the element
    sums of the mode-slope products (prestress.ModePairs); reference: Phi^T Kg_k Phi with Kg_k the
    full-mesh unit-load geometric stiffness (structure.PlateStiffening.unit).  Same sums, another
    order: 1e-11 of the largest entry."""
    case = load_case("aluminium-plate").override({"plate.0.mesh": [10, 5], "structure.modes": 7})
    st = Structure(case)
    red = st.stiff[0]
    full, P = red.full, red.body.Phi
    checked = 0
    for k in range(len(full.unit)):
        ref = P.T @ (full.unit.combine(np.eye(len(full.unit))[k]) @ P)
        got = red.unit.combine(np.eye(len(red.unit))[k]).toarray()
        scale = max(np.abs(ref).max(), 1e-300)
        assert np.abs(got - ref).max() <= 1e-11 * scale, k
        checked += np.abs(ref).max() > 0
    assert checked >= 6                                   # the in-plane loads do stress the plate


def test_mode_pair_sums_do_not_depend_on_the_row_blocks():
    """prestress.ModePairs.chunks: S_e,mn = sum_points w G^m G^n computed by blocks of rows m must give
    the same (ne, pairs) tables in pair order for any block size (1, 3: uneven, N: one block), and
    equal the direct point sums; the same products in another order: 1e-13 of the largest entry."""
    from thermoflex_warp.structure.prestress import ModePairs
    case = load_case("aluminium-plate").override({"plate.0.mesh": [6, 3], "structure.modes": 7})
    b = Structure(case).bodies[0]
    ref = ModePairs(b.fe, b.Phi, chunk=b.nf)
    tables = []
    for chunk in (1, 3, b.nf):
        mp = ModePairs(b.fe, b.Phi, chunk=chunk)
        got = np.zeros((3, mp.ne, len(mp.pairs)))
        for lo, *S in mp.chunks():
            got[:, :, lo:lo + S[0].shape[1]] = S
        tables.append(got)
    ne, nq = ref.ne, ref.nq
    gx, gy, w = (x.reshape(ne, nq, -1) for x in (ref.Gx, ref.Gy, np.broadcast_to(ref.w, ref.Gx.shape)))
    m, n = np.array(ref.pairs).T
    direct = np.stack([(w[:, :, m] * gx[:, :, m] * gx[:, :, n]).sum(1), (w[:, :, m] * gy[:, :, m] * gy[:, :, n]).sum(1),
                       (w[:, :, m] * (gx[:, :, m] * gy[:, :, n] + gy[:, :, m] * gx[:, :, n])).sum(1)])
    scale = np.abs(direct).max()
    assert scale > 0
    for got in tables:
        assert np.abs(got - direct).max() <= 1e-13 * scale


def test_mode_pairs_on_the_device_equal_the_host_ones(device):
    """prestress.ModePairs with ``device``: the modes' slopes at the points and the pair products S
    (kernels/prestress.py) and the unit-load projection Phi^T Kg(N_k) Phi as one device Gram product
    (fe/blocks.DeviceBlocks) against the host's sparse point operators, einsum chunks and BLAS.  The
    same sums in other orders: a slope is a sum of 16 terms (the element's bending dofs), so either
    side's is within 16 eps Gabs of the exact one (Gabs the sum of the terms' magnitudes); an entry of
    S sums nq point products (two for Sxy) of two slopes, so the two sides differ by at most
    2 (2 16 + 2 nq + 2) eps sum_q w Gabs_m Gabs_n.  A projected entry sums 3 ne terms: the
    recursive-sum bound 2 (3 ne) eps |N| |S| plus the two S tables' difference carried through,
    |N| |S_dev - S_host|."""
    from thermoflex_warp.structure.prestress import ModePairs
    case = load_case("aluminium-plate").override({"plate.0.mesh": [7, 4], "structure.modes": 6})
    b = Structure(case, device).bodies[0]
    host, dev = ModePairs(b.fe, b.Phi, chunk=2), ModePairs(b.fe, b.Phi, device=True)
    ref = np.zeros((len(host.pairs), host.ne, 3))
    for lo, *S in host.chunks():
        ref[lo:lo + S[0].shape[1]] = np.stack(S, axis=-1).transpose(1, 0, 2)
    got = dev.S_device.numpy()
    bend = np.flatnonzero(host.direction < 4)
    ne, nq = host.ne, host.nq
    gax, gay = ((abs(D[:, bend]) @ np.abs(host.Phi[bend])).reshape(ne, nq, -1) for D in (host.Dx, host.Dy))
    m, n = np.array(host.pairs).T
    w = host.wq[None, :, None]
    absS = np.stack([(w * gax[:, :, m] * gax[:, :, n]).sum(1), (w * gay[:, :, m] * gay[:, :, n]).sum(1),
                     (w * (gax[:, :, m] * gay[:, :, n] + gay[:, :, m] * gax[:, :, n])).sum(1)], axis=-1)
    eps = np.finfo(float).eps
    assert np.all(np.abs(got - ref) <= 2 * (2 * 16 + 2 * nq + 2) * eps * absS.transpose(1, 0, 2))
    assert np.abs(ref).max() > 0
    N = np.random.default_rng(5).standard_normal((4, host.ne, 3)) * np.array([1.0, 10.0, 100.0])
    Kh, Kd = host.project_constant(N), dev.project_constant(N)
    S_abs, dS = (np.abs(x).reshape(len(host.pairs), -1) for x in (ref, got - ref))
    for k in range(4):
        Nk = np.abs(N[k]).reshape(-1)
        bound = host.unpack(2 * 3 * host.ne * np.finfo(float).eps * (S_abs @ Nk) + dS @ Nk)
        assert np.all(np.abs(Kd[k] - Kh[k]) <= bound)
        assert np.abs(Kh[k]).max() > 0


def test_reduced_invariants_from_the_device_products_equal_the_host_ones(monkeypatch):
    """bodies.ReducedPlate on the device path (CUDA, forced here on the CPU device): Phi^T S_ij Phi,
    Phi^T M Phi and Phi^T K Phi from the device products (S_ij x = mask_i Ms (mask_j x), K x) equal
    the host's sparse products of the same matrices.  The same sums in other orders: an entry is a
    sum over the free dofs of Phi_a (A Phi)_a, within 2 n eps sum |Phi| |A| |Phi| of each other
    (n the terms of a row product, at most 6 x 9 a row here, plus nf for the outer sum).  The bundled
    sandwich: a laminate with B != 0, so its modes carry u and v and every S_ij is exercised."""
    from thermoflex_warp.fe import blocks
    from thermoflex_warp.structure.bodies import ReducedPlate
    case = load_case("sandwich-array").override({"plate.0.mesh": [8, 4], "structure.modes": 0})
    full = Structure(case).bodies[0]
    monkeypatch.setattr(blocks, "DEVICE_BLOCKS", "always")
    dev = ReducedPlate(full, 16, "krylov")
    Phi = dev.Phi
    A = np.abs(Phi)
    n = 54 + Phi.shape[0]
    eps = np.finfo(float).eps
    mats = [(dev.S[i][j], full.S[i][j]) for i in range(3) for j in range(3)] + [(dev.M, full.M), (dev.K, full.K)]
    checked = 0
    for got, Afull in mats:
        ref = Phi.T @ (Afull @ Phi)
        bound = 2 * n * eps * (A.T @ (abs(Afull) @ A))
        assert np.all(np.abs(got.toarray() - ref) <= bound)
        checked += np.abs(ref).max() > 0
    assert checked >= 6
    np.testing.assert_allclose(dev.M.toarray(), np.eye(16), atol=1e-9)        # M-orthonormal modes
