"""The floating-frame term kernels of the full model's device path (kernels/body_terms.py).

Reference: the same sums over the full (3, 3, nf) array B_ij[k] = [i = d(k)] b_j[k] in NumPy
(structure/bodies.FlexiblePlate's host forms): the centrifugal weight sum_ij W_ij B_ij, the rotation
coupling C (sum_bc eps_abc B_cb) and the moments G_ij = sum_k B_ij[k] x_k.  The per-dof results are
sums of three products (bound 4 eps sum |terms|); the moments are sums of nf products in chunks of
CHUNK, then over the chunks (recursive summation of nf terms: nf eps sum |x_k b_j[k]|).  nf spans
several chunks and ends in a partial one.
"""
import numpy as np
import pytest
import warp as wp

from thermoflex_warp.kernels import body_terms as kt

EPS = np.finfo(float).eps
EPS3 = np.zeros((3, 3, 3))
EPS3[0, 1, 2] = EPS3[1, 2, 0] = EPS3[2, 0, 1] = 1.0
EPS3[0, 2, 1] = EPS3[2, 1, 0] = EPS3[1, 0, 2] = -1.0

DEVICES = ["cpu"] + (["cuda:0"] if wp.get_cuda_device_count() else [])


@pytest.mark.parametrize("device", DEVICES)
def test_body_term_kernels_equal_the_full_array_sums(device):
    rng = np.random.default_rng(5)
    nf = 2 * kt.CHUNK + 377
    d = rng.integers(0, 3, nf)
    b = rng.standard_normal((3, nf))
    x = rng.standard_normal(nf)
    W = rng.standard_normal((3, 3))
    C = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    masks = np.stack([(d == i).astype(float) for i in range(3)])
    B = masks[:, None, :] * b[None, :, :]                              # the full array
    dd = wp.array(d.astype(np.int32), dtype=wp.int32, device=device)
    bd = wp.array(b, dtype=wp.float64, device=device)
    out1 = wp.zeros((1, nf), dtype=wp.float64, device=device)
    out3 = wp.zeros((3, nf), dtype=wp.float64, device=device)

    ref = np.einsum("ij,ijk->k", W, B)
    got = kt.weighted(dd, bd, W, out1).numpy()[0]
    assert np.all(np.abs(got - ref) <= 4 * EPS * np.einsum("ij,ijk->k", np.abs(W), np.abs(B)))

    MP = np.einsum("abc,cbk->ak", EPS3, B)
    ref = C @ MP
    got = kt.curl(dd, bd, C, out3).numpy()
    assert np.all(np.abs(got - ref) <= 8 * EPS * (np.abs(C) @ np.abs(MP)))
    assert np.abs(ref).max() > 0.1

    ref = np.einsum("ijk,k->ij", B, x)
    partial = wp.zeros((nf + kt.CHUNK - 1) // kt.CHUNK, dtype=wp.mat33d, device=device)
    G = wp.zeros(1, dtype=wp.mat33d, device=device)
    got = kt.moments(dd, wp.array(x.reshape(1, -1), dtype=wp.float64, device=device), bd, partial, G).numpy()[0]
    assert np.all(np.abs(got - ref) <= nf * EPS * np.einsum("ijk,k->ij", np.abs(B), np.abs(x)))
    # each chunk's part is summed: dropping the last (partial) chunk is seen
    assert partial.shape[0] == 3 and np.abs(partial.numpy()[-1]).max() > 1.0
