"""Block vectors of the LOBPCG (fe/blocks.py): the Warp device blocks against NumPy's.

Reference: the same operations in NumPy / BLAS (HostBlocks).  A Gram entry is a sum of n products,
computed in another order on each side, so the two agree to the classical bound of a recursive
sum, |error| <= n eps sum_r |x_r y_r| (Higham 2002, eq. 3.5) on either side: the test allows twice
that; a linear combination's entries are sums of c products, bounded alike; the residual, the
absolute value and the selection are single operations, exact.  The residual A - B theta is one
multiply and one subtract on the host (two roundings) and one fused multiply-add where nvcc contracts
it (one rounding): each is within u = eps / 2 of the exact value per rounding (Higham 2002, eq. 2.4),
so they differ by at most u |B theta| + 2 u |A - B theta|; the test allows eps (|B theta| + |res|).
"""
import numpy as np
import pytest

from thermoflex_warp.fe.blocks import CHUNK, DeviceBlocks, HostBlocks

EPS = np.finfo(float).eps


@pytest.mark.parametrize("n", [7, CHUNK * 3 + 5, 300_001])
def test_device_blocks_equal_numpy(device, n):
    rng = np.random.default_rng(n)
    X, Y = rng.standard_normal((n, 5)), rng.standard_normal((n, 3)) * np.linspace(1, 1e3, n)[:, None]
    C = rng.standard_normal((8, 4))
    theta = rng.standard_normal(5)
    h, d = HostBlocks(), DeviceBlocks(device)
    Xd, Yd = d.upload(X), d.upload(Y)
    assert d.cols(Xd) == 5 and np.array_equal(d.download(Xd), X)
    bound = 2 * n * EPS * (np.abs(X).T @ np.abs(Y))
    assert np.all(np.abs(d.gram(Xd, Yd) - h.gram(X, Y)) <= bound)
    assert np.all(np.abs(d.norms(Xd) - h.norms(X)) <= 2 * n * EPS * h.norms(X))
    ref = h.lincomb([X, Y], C[:, :4], base=Y[:, :3] @ np.ones((3, 4)))
    got = d.download(d.lincomb([Xd, Yd], C[:, :4], base=d.upload(Y[:, :3] @ np.ones((3, 4)))))
    scale = np.abs(X) @ np.abs(C[:5]) + np.abs(Y) @ np.abs(C[5:]) + np.abs(Y[:, :3] @ np.ones((3, 4)))
    assert np.all(np.abs(got - ref) <= 2 * 9 * EPS * scale)
    A, B = rng.standard_normal((n, 5)), rng.standard_normal((n, 5))
    res = d.download(d.residual(d.upload(A), d.upload(B), theta))
    assert np.all(np.abs(res - h.residual(A, B, theta)) <= EPS * (np.abs(B * theta) + np.abs(res)))
    assert np.array_equal(d.download(d.abs(Xd)), np.abs(X))
    assert np.array_equal(d.download(d.select(Xd, [4, 1])), X[:, [4, 1]])
    assert d.cols(d.select(Xd, [])) == 0 and d.gram(d.select(Xd, []), Yd).shape == (0, 3)
