"""The geometric stiffness as device resultants (structure/resultant_kg.py, issue 18 item 4).

Reference: the host path of the same structure ("direct"): the inertial Kg is the unit-load matrices
combined, ``sum_k c_k Kg(N_k)`` (PatternStack), the thermal one ``Kg(N_T)`` assembled on the host.
The device path forms ``Kg(sum_k c_k N_k)``: the same products summed in another order, so each
entry differs by round-off only.  Bound, derived: an entry of Kg is a sum over the <= 4 elements of
a node pair of Nx G0 + Ny G1 + Nxy G2, and each N is a sum of 12 terms c_k N_k; reordering n terms
moves a sum by at most n eps sum|terms|, so |dKg| <= 4 * 3 * 12 eps sum_k |c_k| max|Kg(N_k)| (the
test takes that bound times 2, for the final additions).  Products: |Kg q - tocsr() q| <=
n_row eps (|Kg| |q|) with n_row <= 9 * 4 nonzeros a bending row (9 node blocks of 4 bending dofs).
"""
import numpy as np
import pytest
import scipy.sparse as sp

from thermoflex_warp import load_case
from thermoflex_warp.model import build_model
from thermoflex_warp.structure.resultant_kg import ResultantKg

EPS = np.finfo(float).eps


def _models(mesh=(8, 4), two=False):
    case = load_case("aluminium-plate")
    o = {"plate.0.mesh": list(mesh)}
    if two:
        p0 = dict(case.to_dict()["plate"][0], mesh=list(mesh))
        o["plate"] = [p0, dict(p0, root=[-0.6, 0.0, 0.0], span_axis=[-1.0, 0.0, 0.0], length=1.5)]
    return [build_model(case.override({**o, "solver.linear_solver": s}), device="cpu", kind="coupled")
            for s in ("direct", "krylov")]


@pytest.mark.parametrize("two", [False, True])
def test_inertial_kg_equals_the_unit_load_sum(two):
    """Kg(sum_k c_k N_k) = sum_k c_k Kg(N_k) (Kg linear in N), to the reordering bound above, for a
    tumbling, accelerating hub."""
    direct, krylov = _models(two=two)
    sd, sk = direct.structure, krylov.structure
    assert not sd.kg_resultants and sk.kg_resultants
    rng = np.random.default_rng(3)
    A = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    Rdd, w, wd = rng.standard_normal(3), np.array([0.3, -0.2, 0.5]), rng.standard_normal(3)
    got = sk.geometric_stiffness(A, Rdd, w, wd)
    sk.kg_resultants = False              # the host path on the same unit resultants (the same membrane solves)
    ref = sk.geometric_stiffness(A, Rdd, w, wd)
    sk.kg_resultants = True
    assert isinstance(got, ResultantKg) and sp.issparse(ref) and got.shape == ref.shape
    bound = 0.0
    for k, (b, st) in enumerate(zip(sk.bodies, sk.stiff)):
        c = st.coefficients(b.C.T @ (A.T @ Rdd), b.C.T @ wd, b.C.T @ w)
        bound = max(bound, sum(abs(ck) * abs(st.unit.combine(np.eye(12)[j])).max() for j, ck in enumerate(c)))
    diff = abs(got.tocsr() - ref).max()
    assert diff <= 2 * 4 * 3 * 12 * EPS * bound, (diff, bound)
    assert abs(ref).max() > 1e3 * diff                       # a real matrix, not round-off
    q = rng.standard_normal(ref.shape[0])
    Kq = got @ q
    assert np.all(np.abs(Kq - got.tocsr() @ q) <= 36 * EPS * (abs(got.tocsr()) @ np.abs(q)) + 1e-300)


def test_thermal_kg_and_sums_equal_the_host_matrices():
    """The thermal prestress of a (T0, T1) field: the device resultants' Kg equals the host path's
    ``thermal_from_load`` bit for bit (the same membrane solve, the same kernel on the same N: the
    resultants are copied as 1 a + 0 a), and ``+``, ``-`` with another ResultantKg or a SciPy matrix
    give the host sums (16 eps of the operands' max: one addition an entry)."""
    direct, krylov = _models()
    for st in krylov.structure.stiff:      # SuperLU's membrane solves, as the host path's (see below for MG's)
        st.multigrid = None
    rng = np.random.default_rng(5)
    nt = direct.thermal.n_dofs
    T = 290.0 + 20.0 * rng.random(nt)
    f_d, Kd = direct.thermal_loads(T)
    f_k, Kk = krylov.thermal_loads(T)
    assert isinstance(Kk, ResultantKg) and sp.issparse(Kd)
    np.testing.assert_array_equal(f_k, f_d)
    scale = abs(Kd).max()
    assert scale > 0.0
    assert abs(Kk.tocsr() - Kd).max() == 0.0
    st = krylov.structure
    Ki = st.geometric_stiffness(np.eye(3), np.zeros(3), np.array([0.0, 0.3, 0.1]), np.zeros(3))
    s = Kk + Ki
    assert isinstance(s, ResultantKg)
    tol = 64 * EPS * (scale + abs(Ki.tocsr()).max())
    assert abs(s.tocsr() - (Kd + Ki.tocsr())).max() <= tol
    assert abs((s - Ki).tocsr() - Kd).max() <= tol
    K = st.K_ff
    for got in (K + Kk, Kk + K):
        assert sp.issparse(got) and abs(got - (K + Kd)).max() <= 16 * EPS * scale
    assert abs((K - Kk) - (K - Kd)).max() <= 16 * EPS * scale
    q = rng.standard_normal(st.nf)
    np.testing.assert_allclose(Kk @ q, Kd @ q, rtol=0, atol=36 * EPS * (abs(Kd) @ np.abs(q)).max())


def test_plate_buffer_follows_its_owner():
    """Two ResultantKg on one plate share its BSR buffer: each product re-assembles what it needs, so
    alternating products give each one's own Kg q (a stale buffer would give the other's)."""
    _, krylov = _models()
    st = krylov.structure
    a = st.geometric_stiffness(np.eye(3), np.zeros(3), np.array([0.0, 0.4, 0.0]), np.zeros(3))
    b = st.geometric_stiffness(np.eye(3), np.array([0.0, 0.0, 2.0]), np.zeros(3), np.zeros(3))
    q = np.random.default_rng(7).standard_normal(st.nf)
    ra, rb = a.tocsr() @ q, b.tocsr() @ q
    assert np.abs(ra - rb).max() > 1e-3 * np.abs(ra).max()
    for _ in range(2):
        np.testing.assert_allclose(a @ q, ra, rtol=1e-12, atol=1e-12 * np.abs(ra).max())
        np.testing.assert_allclose(b @ q, rb, rtol=1e-12, atol=1e-12 * np.abs(rb).max())


def test_membrane_multigrid_solves_equal_superlu():
    """PlateStiffening.solve_membrane by MG-PCG on the device (on blockdiag(I, K_mm): the bending dofs
    held, the load on the membrane dofs) against SuperLU's K_mm solve, for two unit loads of the frame
    motion (x and y acceleration) and a thermal load.  PCG stops at ||r|| <= rtol ||b||, so ||du||_2 <= ||K_mm^-1|| rtol ||b|| <= kappa_2(K_mm)
    rtol ||u||_2 (kappa_2 from the dense eigenvalues); the test allows 10 times that for the recursive
    residual's round-off.  The aluminium plate (B = 0) and the bundled sandwich (B != 0: K_mm with the
    bending dofs held, as the host's)."""
    from thermoflex_warp.structure.stiffening import MEMBRANE_RTOL
    _, krylov = _models()
    sandwich = load_case("sandwich-array").override({"plate.0.mesh": [8, 4], "solver.linear_solver": "krylov"})
    coupled = build_model(sandwich, kind="coupled")
    assert coupled.structure.bodies[0].fe.coupled
    for model in (krylov, coupled):
        _membrane_solves_equal(model, MEMBRANE_RTOL)


def _membrane_solves_equal(krylov, rtol):
    stf = krylov.structure.stiff[0]
    assert stf.membrane_mg is not None and stf.membrane_mg.nd == 2
    Kmm = stf.body.K[stf.mem][:, stf.mem].toarray()
    ev = np.linalg.eigvalsh(Kmm)
    kappa = ev[-1] / ev[0]
    body = stf.body
    loads = [-body.Sbar[0][stf.mem], -body.Sbar[1][stf.mem]]
    T = 300.0 + 15.0 * np.random.default_rng(1).random(krylov.thermal.n_dofs)
    f = body.fe.thermal_load(T)[body.fe.free]
    loads.append(f[stf.mem])
    for F in loads:
        u_ref = stf.lu.solve(F)
        u = stf.solve_membrane(F)
        assert stf.membrane_mg is not None and stf.membrane_iterations > 1
        assert np.linalg.norm(u - u_ref) <= 10 * kappa * rtol * np.linalg.norm(u_ref)


@pytest.mark.parametrize("name, mesh", [("aluminium-plate", (16, 8)), ("sandwich-array", (18, 9))])
def test_prestress_operator_takes_the_membrane_multigrid(monkeypatch, name, mesh):
    """The reduced model's thermal-prestress operator (structure/prestress.py) with the "krylov" solves,
    on the CUDA policy (forced here on the CPU device): H built on the device (prestress_device.py:
    kernels for the pair products, the element loads and the element sums, N (N + 1) / 2 membrane
    solves by MG-PCG), no SuperLU factor.  A solve stops at ||r|| <= rtol ||g||, so each column z has
    ||dz||_2 <= kappa_2(K_mm) rtol ||z||_2 (the single-solve bound above; 10 times that allowed).
    H is affine in the columns z, so it agrees with the host build (SuperLU, exact to round-off) to
    that relative bound of its largest entry; and Kg_r(T) = H^T (T0 - T_ref) agrees with this model's
    own projection Phi^T Kg(N(T)) Phi (its membrane solve by MG-PCG too) to twice it, for a
    non-uniform (T0, T1).  The aluminium plate (one field, nested grids) and the bundled sandwich (B != 0,
    an odd element count: non-nested coarsening)."""
    import copy
    from thermoflex_warp.structure import stiffening
    from thermoflex_warp.structure.prestress import ReducedThermalPrestress
    from thermoflex_warp.structure.stiffening import MEMBRANE_RTOL
    monkeypatch.setattr(stiffening, "COLUMNS_ON_DEVICE", "always")       # the CUDA policy, on the CPU device
    case = load_case(name).override({"plate.0.mesh": list(mesh), "structure.modes": 5})
    st = build_model(case.override({"solver.linear_solver": "krylov"}), device="cpu", kind="coupled").structure
    sk = st.stiff[0]
    full = sk.full
    assert full.multigrid is not None
    Kmm = full.body.K[full.mem][:, full.mem].toarray()
    ev = np.linalg.eigvalsh(Kmm)
    bound = 10 * ev[-1] / ev[0] * MEMBRANE_RTOL
    G = np.random.default_rng(4).standard_normal((full.mem.size, 3))
    Z = full.solve_membrane_columns(G)
    Zref = np.linalg.solve(Kmm, G)
    assert np.all(np.linalg.norm(Z - Zref, axis=0) <= bound * np.linalg.norm(Zref, axis=0))
    mesh_ = st.meshes[0]
    rng = np.random.default_rng(1)
    T = np.zeros(mesh_.n_thermal_dofs)
    T[0::2] = 290.0 + 30.0 * rng.random(mesh_.n_nodes)
    T[1::2] = rng.normal(0.0, 20.0, mesh_.n_nodes)
    got = sk.thermal_fast(T).toarray()
    assert sk.prestress.built_on == "device" and sk.prestress.membrane_iterations.min() > 1
    assert full._lu is None                                  # no factor was made
    host_stiff = copy.copy(full)
    host_stiff.multigrid = None
    host = ReducedThermalPrestress(host_stiff, sk.body, pairs=sk.pairs)
    assert host.built_on == "host"
    assert np.abs(sk.prestress.H - host.H).max() <= bound * np.abs(host.H).max()
    ref = sk.thermal(T).toarray()
    assert np.abs(ref).max() > 1e-3 * np.abs(host.H).max()
    assert np.abs(got - ref).max() <= 2 * bound * np.abs(ref).max()
