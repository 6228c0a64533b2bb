"""Device reductions against NumPy: the reduced model's projection y = basis (x[::stride] - offset)
(kernels/reduced.py: three passes of fixed-order partial sums), GMRES's row dots (kernels/multigrid.py)
and the thermal step's max reductions (kernels/vector.py).

Reference: a sum of n products computed in any order is within n eps sum_r |b_r (x_r - offset)| of
the exact sum (Higham 2002, eq. 3.5), and NumPy's within the same: the tests allow twice that.  The
sizes cover a row shorter than 8 (one partial sum), the minimum of 1024 partial sums, and many rows
with few partials; the offset and the stride are those of the prestress operator's T0 read.  A max is
exact in any order, so those are compared for equality."""
import numpy as np
import pytest
import warp as wp

from thermoflex_warp.kernels import reduced as kr

EPS = np.finfo(float).eps


@pytest.mark.parametrize("rows, n", [(3, 5), (20, 50_001), (210, 4000), (1, 300_000)])
def test_projection_equals_numpy(device, rows, n):
    rng = np.random.default_rng(rows + n)
    basis = rng.standard_normal((rows, n))
    for stride, offset in ((1, 0.0), (2, 293.15)):
        x = 290.0 + 10.0 * rng.random(n * stride)
        proj = kr.Projector(rows, n, device)
        assert 1 <= proj.partial.shape[1] <= max(n // 8, 1) or n < 8
        got = proj(wp.array(basis, dtype=wp.float64, device=device), wp.array(x, dtype=wp.float64, device=device),
                   offset=offset, x_stride=stride).numpy()
        xs = x[::stride] - offset
        ref = basis @ xs
        assert np.all(np.abs(got - ref) <= 2 * n * EPS * (np.abs(basis) @ np.abs(xs)))


def test_partial_columns_fill_the_threads():
    """About THREADS threads in the first pass, never fewer than 1024 partials (where the row allows) nor
    more than n / 8."""
    assert kr.partial_columns(20, 10 ** 6) == kr.THREADS // 20
    assert kr.partial_columns(210, 169_071) == kr.THREADS // 210
    assert kr.partial_columns(1000, 10 ** 6) == 1024
    assert kr.partial_columns(20, 4000) == 500 and kr.partial_columns(3, 5) == 5


@pytest.mark.parametrize("n", [7, 1000, 300_007])
def test_gmres_row_dots_equal_numpy(device, n):
    """kernels/multigrid.row_dots (GMRES's Gram-Schmidt inner products: strided partial sums, a second
    device pass, the last sums on the host) against NumPy: within 2 (6 n) eps sum |v w| (the same bound,
    6 n products a row)."""
    from thermoflex_warp.kernels import multigrid as km
    rng = np.random.default_rng(n)
    V, w = rng.standard_normal((4, n, 6)), rng.standard_normal((n, 6))
    Vd = wp.array(V, dtype=km.vec6d, device=device)
    wd = wp.array(w, dtype=km.vec6d, device=device)
    out = tuple(wp.zeros((4, c), dtype=wp.float64, device=device) for c in km.dot_parts(n))
    for k in (1, 3):
        got = km.row_dots(Vd, k, wd, out)
        ref = np.einsum("ind,nd->i", V[:k], w)
        bound = 2 * 6 * n * EPS * np.einsum("ind,nd->i", np.abs(V[:k]), np.abs(w))
        assert got.shape == (k,) and np.all(np.abs(got - ref) <= bound)


@pytest.mark.parametrize("n", [5, 1000, 3 * 16384 + 5])
def test_max_reductions_equal_numpy(device, n):
    """kernels/vector.py's max reductions on max_threads(n) threads, each thread striding over the
    entries (one atomic a thread), equal NumPy's max exactly (a max is exact in any order); a
    non-finite T1 counts as +inf in pass_change, and update_change flags it and leaves it out of the
    change.  n = 3 MAX_THREADS + 5 runs the strided loop more than once a thread."""
    from thermoflex_warp.kernels import vector as kv
    rng = np.random.default_rng(n)
    T0, T1, scale = rng.standard_normal(n), rng.standard_normal(n), rng.random(n)
    P = kv.max_threads(n)
    assert P == min(n, kv.MAX_THREADS)
    d = dict(dtype=wp.float64, device=device)
    out = wp.zeros(2, **d)
    wp.launch(kv.pass_change_kernel, dim=P, inputs=[wp.array(T1, **d), wp.array(T0, **d), wp.array(scale, **d), out, P],
              device=device)
    assert np.array_equal(out.numpy(), [np.max(np.abs(scale * (T1 - T0))), np.max(np.abs(scale * T1))])
    m = wp.zeros(1, **d)
    wp.launch(kv.abs_max_kernel, dim=P, inputs=[wp.array(T1, **d), wp.array(scale, **d), m, P], device=device)
    assert m.numpy()[0] == np.max(np.abs(scale * T1))
    T1[n // 2] = np.inf
    out.zero_()
    wp.launch(kv.pass_change_kernel, dim=P, inputs=[wp.array(T1, **d), wp.array(T0, **d), wp.array(scale, **d), out, P],
              device=device)
    assert np.all(out.numpy() == np.inf)
    # update_change: V1 += dV everywhere, change = max |scale g_dt dV| over the finite ones, bad set
    coef = np.zeros(len(kv.COEF))
    coef[5] = 0.3
    V1, dV = rng.standard_normal(n), rng.standard_normal(n)
    dV[n - 1] = np.nan
    V1d, change, bad = wp.array(V1, **d), wp.zeros(1, **d), wp.zeros(1, dtype=wp.int32, device=device)
    wp.launch(kv.update_change_kernel, dim=P, inputs=[V1d, wp.array(dV, **d), wp.array(scale, **d),
                                                      wp.array(coef, **d), change, bad, P], device=device)
    assert np.array_equal(V1d.numpy(), V1 + dV, equal_nan=True)
    assert change.numpy()[0] == np.max(np.abs(scale * 0.3 * dV)[:-1]) and bad.numpy()[0] == 1
