"""The device projection y = basis (x[::stride] - offset) (kernels/reduced.py: three passes of
fixed-order partial sums) against NumPy's product.

Reference: a sum of n products computed in any order is within n eps sum_r |b_r (x_r - offset)| of
the exact sum (Higham 2002, eq. 3.5), and NumPy's within the same: the test allows twice that.  The
sizes cover a row shorter than 8 (one partial sum), the minimum of 1024 partial sums, and many rows
with few partials; the offset and the stride are those of the prestress operator's T0 read."""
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


@pytest.mark.parametrize("n", [7, 1000, 200_003])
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
