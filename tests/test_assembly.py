"""Fixed-pattern gather assembly (kernels/assembly.py) against straightforward SciPy COO assembly."""
import numpy as np
import warp as wp

from thermoflex_warp.fe.assembly import FixedPattern
from thermoflex_warp.fe.mesh import PlateMesh
from thermoflex_warp.fe.thermal import PlateThermal
from types import SimpleNamespace as NS


def test_gather_equals_coo_assembly(device):
    """Random element blocks: the gather (fixed summation order) equals SciPy's duplicate summation to round-off."""
    m = PlateMesh(2.0, 1.0, 5, 3)
    rng = np.random.default_rng(1)
    for dofs, n in ((m.thermal_element_dofs, m.n_thermal_dofs), (m.structural_element_dofs, m.n_structural_dofs)):
        pat = FixedPattern(dofs, n, device=device)
        ev = rng.standard_normal((m.n_elements, dofs.shape[1], dofs.shape[1]))
        A = pat.matrix(wp.array(ev, dtype=wp.float64, device=device))
        B = pat.reference_matrix(ev)
        assert A.nnz == B.nnz
        assert abs(A - B).max() <= 1e-14 * abs(B).max()
        vv = rng.standard_normal((m.n_elements, dofs.shape[1]))
        np.testing.assert_allclose(pat.vector(wp.array(vv, dtype=wp.float64, device=device)),
                                   pat.reference_vector(vv), rtol=1e-14, atol=1e-14)


def test_thermal_constant_operators(device):
    """Capacity sums to rho c h A (T0 rows) and rho c h^3/12 A (T1 rows); conduction annihilates a
    uniform T0 (no root sink) and both matrices are symmetric positive (semi-)definite."""
    m = PlateMesh(1.5, 0.5, 6, 2)
    plate = NS(thickness=0.003, top_emissivity=0.8, bottom_emissivity=0.7, root_conductance=0.0)
    mat = NS(density=2000.0, specific_heat=900.0, conductivity=100.0, conductivity_z=20.0)
    th = PlateThermal(m, plate, mat, 293.15, device)
    C, K = th.C.toarray(), th.K.toarray()
    rc, h, A = 2000.0 * 900.0, 0.003, m.area
    assert np.isclose(C[0::2, 0::2].sum(), rc * h * A, rtol=1e-13)
    assert np.isclose(C[1::2, 1::2].sum(), rc * h ** 3 / 12 * A, rtol=1e-13)
    assert np.allclose(C, C.T, atol=0) and np.allclose(K, K.T, rtol=1e-14, atol=1e-14 * abs(K).max())
    ones = np.zeros(m.n_thermal_dofs)
    ones[0::2] = 1.0
    assert np.max(np.abs(K @ ones)) < 1e-12 * abs(K).max()
    # k_z h couples T1 like a mass: the T1 block of K acting on a uniform T1 sums to k_z h A
    t1 = np.zeros(m.n_thermal_dofs)
    t1[1::2] = 1.0
    assert np.isclose((K @ t1)[1::2].sum(), 20.0 * h * A, rtol=1e-12)
    assert np.min(np.linalg.eigvalsh(C)) > 0
    assert np.min(np.linalg.eigvalsh(K)) > -1e-9 * abs(K).max()


def test_coupled_step_with_gathers_equals_straightforward_assembly(device, monkeypatch):
    """The whole optimised path (fixed patterns, gathers on the device, kept patterns) against the
    straightforward one (SciPy COO duplicate summation of the same element arrays, on the host):
    a short full-model coupled run records the same tip deflection and temperatures.  Only the
    summation order differs (round-off 1e-16), carried through Newton: allow 1e-10 relative."""
    from thermoflex_warp import load_case
    from thermoflex_warp.simulation import Simulation
    case = load_case("aluminium-plate").override({"plate.0.mesh": [6, 3], "solver.t_end": 0.5,
                                                  "attitude.angular_velocity": [0.0, 0.02, 0.01]})
    fast = Simulation(case, device=device).run(progress=False)
    monkeypatch.setattr(FixedPattern, "matrix", lambda self, ev: self.reference_matrix(ev.numpy()))
    monkeypatch.setattr(FixedPattern, "vector", lambda self, ev: self.reference_vector(ev.numpy()))
    slow = Simulation(case, device=device).run(progress=False)
    for name in ("tip_deflection", "tip_temperature_mean", "tip_temperature_difference"):
        a, b = fast[name], slow[name]
        assert np.max(np.abs(a)) > 0
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(a)), name


def test_pattern_stack_combines_like_the_sum_of_its_matrices():
    """assembly.PatternStack.combine(c) = sum_k c_k A_k (the definition), for overlapping patterns
    (dense k x nnz storage) and for disjoint ones (one value and owner per entry, as the direction
    blocks S_ij = m_i Ms m_j of a plate's mass); same products, at most one addition order apart:
    1e-15 of the largest term."""
    import scipy.sparse as sp
    from thermoflex_warp.fe.assembly import PatternStack
    rng = np.random.default_rng(5)
    A = sp.random(40, 40, density=0.2, random_state=6, format="csr") + sp.eye(40)
    masks = [sp.diags((np.arange(40) % 3 == i).astype(float)) for i in range(3)]
    disjoint = [(masks[i] @ A @ masks[j]).tocsr() for i in range(3) for j in range(3)]
    overlapping = [sp.random(40, 40, density=0.2, random_state=s, format="csr") for s in range(4)] + [A]
    for mats, expect_disjoint in ((disjoint, True), (overlapping, False)):
        st = PatternStack(mats)
        assert st.disjoint == expect_disjoint and len(st) == len(mats)
        c = rng.normal(size=len(mats))
        ref = sum(ck * m for ck, m in zip(c, mats)).toarray()
        scale = max(abs(ck) * abs(m).max() for ck, m in zip(c, mats))
        assert np.abs(st.combine(c).toarray() - ref).max() <= 1e-15 * len(mats) * scale


def test_free_dof_geometric_stiffness_is_the_sliced_matrix():
    """PlateFE.geometric_stiffness(free=True) takes the free-dof entries out of the assembled values by
    a precomputed map instead of slicing the full matrix: the definition is Kg[free][:, free], so
    values, column indices and row pointers must be the same arrays exactly (no arithmetic), for
    every root support (its free dofs) and an element-varying N."""
    from dataclasses import replace
    from thermoflex_warp import load_case
    from thermoflex_warp.fe.plate import PlateFE
    case = load_case("aluminium-plate")
    rng = np.random.default_rng(3)
    frees = set()
    for inplane in ("clamped", "sliding", "determinate"):
        fe = PlateFE(PlateMesh(1.0, 0.5, 6, 3), replace(case.plates[0], root_inplane=inplane), case.section_of(0))
        frees.add(fe.free.size)
        N = rng.normal(size=(fe.mesh.n_elements, fe.nq, 3))
        full = fe.reduce(fe.geometric_stiffness(N))
        got = fe.geometric_stiffness(N, free=True)
        assert got.shape == full.shape == (fe.free.size, fe.free.size)
        assert np.array_equal(got.indptr, full.indptr) and np.array_equal(got.indices, full.indices)
        assert np.array_equal(got.data, full.data)
    assert len(frees) == 3


def test_device_bsr_assembly_equals_the_host_csr(device):
    """PlateFE.assemble_constant_device: K and Ms as 6 x 6 BSR on the device by one gather each (and
    PlateThermal's C, K as nf x nf BSR), the CSR gather map permuted into the BSR value order -- the same sums in the same order, so every
    block equals the host CSR's entries bit for bit (the reference: the host matrix converted to
    BSR); a second assembly into the same matrix (refresh in place) gives the same."""
    import scipy.sparse as sp
    from thermoflex_warp import load_case
    from thermoflex_warp.fe.multigrid import to_scipy
    from thermoflex_warp.fe.plate import PlateFE
    case = load_case("aluminium-plate")
    fe = PlateFE(PlateMesh(1.0, 0.5, 6, 3), case.plates[0], case.section_of(0), device=device)
    Kd, Md = fe.assemble_constant_device()
    for dev_mat, host in ((Kd, fe.K), (Md, fe.Ms)):
        got = to_scipy(dev_mat)
        assert got.shape == host.shape and got.nnz == host.nnz
        diff = (got - host).tocsr()
        diff.eliminate_zeros()
        assert diff.nnz == 0
    th = PlateThermal(fe.mesh, case.plates[0], case.section_of(0), 293.15, device)
    C, Kt, f = th.assemble_constant()
    Cd, Ktd, fd = th.assemble_constant_device()
    for dev_mat, host in ((Cd, C), (Ktd, Kt)):
        diff = (to_scipy(dev_mat) - host).tocsr()
        diff.eliminate_zeros()
        assert to_scipy(dev_mat).nnz == host.nnz and diff.nnz == 0
    assert np.array_equal(fd.numpy(), f)
    K2 = fe.pattern.block_gather(6)
    assert K2 is fe.pattern.block_gather(6)                    # built once
    # nonsymmetric element matrices: the block layout places (row, column) within each block
    R = wp.array(np.random.default_rng(4).normal(size=(fe.mesh.n_elements, 24, 24)), dtype=wp.float64, device=device)
    assert abs(to_scipy(K2.matrix(R)) - fe.pattern.matrix(R)).max() == 0.0
    ne = fe.mesh.n_elements
    Ke = wp.zeros((ne, 24, 24), dtype=wp.float64, device=device)
    assert abs(to_scipy(K2.matrix(Ke, out=Kd))).max() == 0.0   # refreshed in place with zero elements
    # dofs in whole blocks but not node-major within a node (reversed): the general path's permuted map
    from thermoflex_warp.fe.assembly import FixedPattern
    ed = np.asarray(fe.mesh.structural_element_dofs).reshape(ne, 4, 6)[..., ::-1].reshape(ne, 24)
    general = FixedPattern(ed, fe.n, device=device)
    assert general.node_maps is None and fe.pattern.node_maps is not None
    assert abs(to_scipy(general.block_gather(6).matrix(R)) - general.matrix(R)).max() == 0.0


def test_node_block_maps_equal_the_entry_maps():
    """FixedPattern's pattern and gather maps from the node-level pattern (dofs in whole node blocks:
    the plate's six, the thermal fields of a node) are the arrays of the general path over all
    element entries -- indices, row pointers, gather offsets and sources, equal element for element
    (the gather's summation order is the same, so every assembled value is too), on even and odd
    meshes; a one-dof-a-node pattern and scrambled dof lists take the general path."""
    from thermoflex_warp.fe import assembly as asm
    for nx, ny in ((3, 2), (8, 4), (7, 3)):
        m = PlateMesh(2.0, 1.0, nx, ny)
        for ed, n, B in ((m.structural_element_dofs, m.n_structural_dofs, 6), (m.thermal_dofs(2), 2 * m.n_nodes, 2),
                         (m.thermal_dofs(3), 3 * m.n_nodes, 3)):
            ed = np.asarray(ed, dtype=np.int64)
            assert asm._node_block_size(ed) == B
            for x, y in zip(asm._node_block_maps(ed, n), asm._entry_maps(ed, n)):
                assert x.dtype == y.dtype and np.array_equal(x, y)
    m = PlateMesh(2.0, 1.0, 4, 2)
    assert asm._node_block_maps(np.asarray(m.thermal_dofs(1), dtype=np.int64), m.n_nodes) is None
    scrambled = np.asarray(m.structural_element_dofs, dtype=np.int64)[:, ::-1]
    assert asm._node_block_maps(scrambled, m.n_structural_dofs) is None
