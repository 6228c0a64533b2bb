"""Block vectors of the LOBPCG in fe/eigen.py: the few dense operations it needs, on the host or on
the Warp device.

:class:`HostBlocks` holds a block of c vectors of length n as a NumPy (n, c) array (BLAS);
:class:`DeviceBlocks` as a Warp (c, n) array on the device (kernels/blocks.py), so that on a GPU
the block vectors never cross to the host: only the small Gram matrices (c x c') do, for the
Cholesky-QR and the Rayleigh-Ritz eigenproblems, which stay on the host (LAPACK on at most
(3 c)^2 entries).  The Gram products are chunked sums in a fixed order (deterministic); they agree
with BLAS's to the round-off bound of a sum of n products, n eps sum_r |x_r y_r|.

Which one the eigensolver takes: :func:`blocks_for` (the device blocks on CUDA, where the host
copies of the blocks and NumPy's dense algebra over 1e6 x 60 arrays were most of the 580x290
setup's host time; the host blocks on the CPU, where BLAS is the faster of the two).
"""
import numpy as np
import warp as wp

from ..kernels import blocks as kb

#: "cuda": device blocks on CUDA devices, host blocks on the CPU; "always" / "never" force one
DEVICE_BLOCKS = "cuda"
#: Gram sums: chunks of at least CHUNK entries, at most CHUNKS of them
CHUNK, CHUNKS = 256, 1024


class HostBlocks:
    """NumPy blocks (n, c)."""

    device = None

    def upload(self, X):
        return np.ascontiguousarray(X, dtype=np.float64)

    def download(self, X):
        return X

    def cols(self, X):
        return X.shape[1]

    def gram(self, X, Y):
        """X^T Y (host (a, b))."""
        return X.T @ Y

    def lincomb(self, blocks, C, base=None):
        """base + sum_k blocks[k] C_k, C_k the rows of C (host, (sum of the blocks' columns, b)) that
        belong to block k."""
        out, row = (0.0 if base is None else base), 0
        for X in blocks:
            c = X.shape[1]
            out = out + X @ C[row:row + c]
            row += c
        return out

    def residual(self, A, B, theta):
        return A - B * theta

    def norms(self, X):
        return np.linalg.norm(X, axis=0)

    def abs(self, X):
        return np.abs(X)

    def select(self, X, cols):
        return X[:, np.asarray(cols, dtype=int)]


class DeviceBlocks:
    """Warp blocks (c, n) on ``device`` (kernels/blocks.py)."""

    def __init__(self, device):
        self.device = device

    def _empty(self, shape):
        return wp.empty(shape, dtype=wp.float64, device=self.device)

    def upload(self, X):
        """A host (n, c) block on the device as (c, n) (a device block passes through)."""
        if isinstance(X, wp.array):
            return X
        return wp.array(np.ascontiguousarray(np.asarray(X, dtype=np.float64).T), dtype=wp.float64, device=self.device)

    def download(self, X):
        return np.ascontiguousarray(X.numpy().T)

    def cols(self, X):
        return X.shape[0]

    def gram(self, X, Y):
        a, b, n = X.shape[0], Y.shape[0], X.shape[1]
        if a == 0 or b == 0 or n == 0:
            return np.zeros((a, b))
        chunk = max(CHUNK, -(-n // CHUNKS))
        nch = -(-n // chunk)
        partial = self._empty((nch, a, b))
        out = self._empty((a, b))
        wp.launch(kb.gram_partial_kernel, dim=(nch, a, b), inputs=[X, Y, chunk, partial], device=self.device)
        wp.launch(kb.chunk_sum_kernel, dim=(a, b), inputs=[partial, out], device=self.device)
        return out.numpy()

    def lincomb(self, blocks, C, base=None):
        C = np.ascontiguousarray(C, dtype=np.float64)
        n, b = blocks[0].shape[1], C.shape[1]
        out = wp.zeros((b, n), dtype=wp.float64, device=self.device) if base is None else wp.clone(base)
        if b == 0:
            return out
        Cd = wp.array(C, dtype=wp.float64, device=self.device)
        row = 0
        for X in blocks:
            if X.shape[0]:
                wp.launch(kb.lincomb_kernel, dim=(b, n), inputs=[X, Cd, row, out], device=self.device)
            row += X.shape[0]
        return out

    def residual(self, A, B, theta):
        out = self._empty(A.shape)
        th = wp.array(np.asarray(theta, dtype=np.float64), dtype=wp.float64, device=self.device)
        wp.launch(kb.residual_kernel, dim=A.shape, inputs=[A, B, th, out], device=self.device)
        return out

    def norms(self, X):
        return np.sqrt(np.maximum(np.diag(self.gram(X, X)), 0.0))

    def abs(self, X):
        out = self._empty(X.shape)
        wp.launch(kb.abs_kernel, dim=X.shape, inputs=[X, out], device=self.device)
        return out

    def select(self, X, cols):
        cols = np.asarray(cols, dtype=np.int32)
        out = self._empty((cols.size, X.shape[1]))
        if cols.size:
            rows = wp.array(cols, dtype=wp.int32, device=self.device)
            wp.launch(kb.select_kernel, dim=out.shape, inputs=[X, rows, out], device=self.device)
        return out


def on_device(device) -> bool:
    """True where the reduced setup's dense work (the eigensolver's blocks and operators, the reduced
    plate's projections) runs on ``device`` itself (see :data:`DEVICE_BLOCKS`)."""
    return DEVICE_BLOCKS == "always" or (DEVICE_BLOCKS == "cuda" and wp.get_device(device).is_cuda)


def blocks_for(device):
    """The block backend of the eigensolver on ``device`` (:func:`on_device`)."""
    return DeviceBlocks(device) if on_device(device) else HostBlocks()
