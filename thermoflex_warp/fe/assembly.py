"""Fixed sparsity patterns and gather maps: element blocks -> SciPy CSR values.

The pattern of a mesh is built once (:class:`FixedPattern`); every later assembly only
refreshes the values by the deterministic gather kernel of ``kernels/assembly.py``.
"""
import numpy as np
import scipy.sparse as sp
import warp as wp

from ..kernels import assembly as kasm
from ..timing import timed


def _gather_map(target: np.ndarray, n_out: int):
    """Offsets and source indices such that out[i] = sum(values[source[offsets[i]:offsets[i+1]]])."""
    order = np.argsort(target, kind="stable")
    counts = np.bincount(target, minlength=n_out)
    offsets = np.zeros(n_out + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    return offsets.astype(np.int32), order.astype(np.int32)


class FixedPattern:
    """Sparsity pattern and gather maps of element blocks with dof lists ``elem_dofs`` (ne, nd).

    Element matrices are laid out as a flat array (ne * nd * nd), row-major per element;
    element vectors as (ne * nd).
    """

    def __init__(self, elem_dofs: np.ndarray, n_dofs: int, device="cpu"):
        elem_dofs = np.asarray(elem_dofs, dtype=np.int64)
        self.elem_dofs = elem_dofs
        self.n_elements, self.nd = elem_dofs.shape
        self.n_dofs = int(n_dofs)
        self.device = device
        rows = np.repeat(elem_dofs, self.nd, axis=1).ravel()
        cols = np.tile(elem_dofs, (1, self.nd)).ravel()
        key = rows * self.n_dofs + cols
        uniq, inverse = np.unique(key, return_inverse=True)
        self.indices = (uniq % self.n_dofs).astype(np.int32)
        row_of = uniq // self.n_dofs
        self.indptr = np.zeros(self.n_dofs + 1, dtype=np.int32)
        np.cumsum(np.bincount(row_of, minlength=self.n_dofs), out=self.indptr[1:])
        self.nnz = uniq.size
        off, src = _gather_map(inverse, self.nnz)
        self._m_offsets = wp.array(off, dtype=wp.int32, device=device)
        self._m_source = wp.array(src, dtype=wp.int32, device=device)
        voff, vsrc = _gather_map(elem_dofs.ravel(), self.n_dofs)
        self._v_offsets = wp.array(voff, dtype=wp.int32, device=device)
        self._v_source = wp.array(vsrc, dtype=wp.int32, device=device)
        self._m_out = wp.zeros(self.nnz, dtype=wp.float64, device=device)
        self._v_out = wp.zeros(self.n_dofs, dtype=wp.float64, device=device)

    def matrix_values(self, elem_values: wp.array, out: wp.array = None) -> wp.array:
        """CSR data (device array, length nnz; ``out`` if given) from element matrices (any shape,
        ne*nd*nd values)."""
        flat = elem_values.reshape((self.n_elements * self.nd * self.nd,))
        out = self._m_out if out is None else out
        kasm.launch_gather(self._m_offsets, self._m_source, flat, out, self.device)
        return out

    def block_gather(self, block: int = 6) -> "BlockGather":
        """The pattern as a BSR matrix of ``block`` x ``block`` blocks on the device, assembled from
        element matrices without a host copy (built once and kept: :class:`BlockGather`)."""
        cache = self.__dict__.setdefault("_block_gathers", {})
        if block not in cache:
            cache[block] = BlockGather(self, block)
        return cache[block]

    def vector_values(self, elem_values: wp.array, out: wp.array = None) -> wp.array:
        """Assembled dof vector (device array; ``out`` if given) from element vectors (ne*nd values)."""
        flat = elem_values.reshape((self.n_elements * self.nd,))
        out = self._v_out if out is None else out
        kasm.launch_gather(self._v_offsets, self._v_source, flat, out, self.device)
        return out

    def matrix(self, elem_values: wp.array) -> sp.csr_matrix:
        """SciPy CSR matrix on the host from element matrices (device array)."""
        with timed("assembly"):
            data = self.matrix_values(elem_values).numpy().copy()
        # copies of the pattern: SciPy may edit a matrix's index arrays in place (eliminate_zeros, sort)
        return sp.csr_matrix((data, self.indices.copy(), self.indptr.copy()), shape=(self.n_dofs, self.n_dofs))

    def vector(self, elem_values: wp.array) -> np.ndarray:
        """Assembled dof vector on the host from element vectors (ne*nd values)."""
        with timed("assembly"):
            return self.vector_values(elem_values).numpy().copy()

    def reference_matrix(self, elem_values: np.ndarray) -> sp.csr_matrix:
        """Straightforward SciPy COO assembly (for checks): duplicates summed by SciPy."""
        ev = np.asarray(elem_values).reshape(self.n_elements * self.nd * self.nd)
        rows = np.repeat(self.elem_dofs, self.nd, axis=1).ravel()
        cols = np.tile(self.elem_dofs, (1, self.nd)).ravel()
        return sp.coo_matrix((ev, (rows, cols)), shape=(self.n_dofs, self.n_dofs)).tocsr()

    def reference_vector(self, elem_values: np.ndarray) -> np.ndarray:
        """Straightforward NumPy assembly of element vectors (for checks)."""
        ev = np.asarray(elem_values).reshape(self.n_elements * self.nd)
        return np.bincount(self.elem_dofs.ravel(), weights=ev, minlength=self.n_dofs)


class BlockGather:
    """A FixedPattern whose dofs are node-major (dof = block * node + c, as the plate's six) as a
    warp.sparse BSR matrix of block x block blocks on the pattern's device (issue 18 item 4): the
    gather map permuted once into the BSR value order, so that one gather launch writes the
    blocks' values from the element matrices -- the same sums in the same order as the CSR
    values of :meth:`FixedPattern.matrix_values`, entry for entry, and nothing crosses to the host.
    Every block of an element pattern is full (an element couples all dofs of its nodes); a pattern
    with a partial block is refused."""

    def __init__(self, pattern: FixedPattern, block: int):
        n, device = pattern.n_dofs, pattern.device
        if n % block:
            raise ValueError(f"{n} dofs are not whole blocks of {block}")
        nb = n // block
        indptr = pattern.indptr.astype(np.int64)
        rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
        cols = pattern.indices.astype(np.int64)
        bkey = (rows // block) * nb + cols // block
        ukeys, k = np.unique(bkey, return_inverse=True)             # blocks in (block row, block column) order
        if ukeys.size * block * block != pattern.nnz:
            raise ValueError("the pattern has partial blocks: not a node-major element pattern")
        slot = k * (block * block) + (rows % block) * block + cols % block
        perm = np.empty_like(slot)
        perm[slot] = np.arange(slot.size)                           # BSR value s <- CSR entry perm[s]
        off = pattern._m_offsets.numpy().astype(np.int64)
        src = pattern._m_source.numpy()
        lengths = np.diff(off)[perm]
        new_off = np.zeros(slot.size + 1, dtype=np.int64)
        np.cumsum(lengths, out=new_off[1:])
        take = np.repeat(off[perm] - new_off[:-1], lengths) + np.arange(new_off[-1])
        self.block, self.nb, self.device, self.nnzb = block, nb, device, int(ukeys.size)
        self._offsets = wp.array(new_off.astype(np.int32), dtype=wp.int32, device=device)
        self._source = wp.array(src[take], dtype=wp.int32, device=device)
        self._brows = wp.array((ukeys // nb).astype(np.int32), dtype=wp.int32, device=device)
        self._bcols = wp.array((ukeys % nb).astype(np.int32), dtype=wp.int32, device=device)
        self.n_elements, self.nd = pattern.n_elements, pattern.nd

    def matrix(self, elem_values: wp.array, out=None):
        """The device BSR matrix (``out``, a matrix of this layout, refreshed in place if given) of the
        element matrices ``elem_values`` (ne * nd * nd values on the device)."""
        import warp.sparse as wps
        if out is None:
            if getattr(self, "_template", None) is None:       # the block structure, sorted once
                btype = wp.types.matrix(shape=(self.block, self.block), dtype=wp.float64)
                self._template = wps.bsr_from_triplets(self.nb, self.nb, self._brows, self._bcols,
                                                       wp.zeros(self.nnzb, dtype=btype, device=self.device),
                                                       prune_numerical_zeros=False)
            out = wps.bsr_copy(self._template, structure_only=True)
        flat = elem_values.reshape((self.n_elements * self.nd * self.nd,))
        vals = out.values[: self.nnzb].view(wp.float64).reshape((self.nnzb * self.block * self.block,))
        kasm.launch_gather(self._offsets, self._source, flat, vals, self.device)
        return out


class PatternStack:
    """Several sparse matrices of one shape on their union pattern, so that linear combinations
    ``sum_k c_k A_k`` cost one dense (k x nnz) product instead of k sparse additions.  Matrices
    with disjoint patterns (e.g. the direction blocks S_ij of a plate's mass) are stored as one
    value and one owner index per entry instead (1/k of the memory): ``c[owner] * values``."""

    def __init__(self, matrices):
        mats = [sp.csr_matrix(m) for m in matrices]
        for m in mats:
            m.eliminate_zeros()
        shape = mats[0].shape
        union = sp.csr_matrix(shape)
        for m in mats:
            union = union + sp.csr_matrix((np.ones(m.nnz), m.indices, m.indptr), shape=shape)
        union = union.tocsr()
        union.sort_indices()
        self.indices, self.indptr, self.shape = union.indices.copy(), union.indptr.copy(), shape
        self.k = len(mats)
        rows = np.repeat(np.arange(shape[0]), np.diff(self.indptr))
        key = rows.astype(np.int64) * shape[1] + self.indices
        positions = []
        for m in mats:
            c = m.tocoo()
            positions.append((np.searchsorted(key, c.row.astype(np.int64) * shape[1] + c.col), c.data))
        self.disjoint = bool(np.all(union.data <= 1.0))       # union.data counts the owners of each entry
        if self.disjoint:
            self.values = np.zeros(union.nnz)
            self.owner = np.zeros(union.nnz, dtype=np.int16)
            for k, (pos, vals) in enumerate(positions):
                np.add.at(self.values, pos, vals)
                self.owner[pos] = k
            self.data = None
        else:
            self.data = np.zeros((self.k, union.nnz))
            for k, (pos, vals) in enumerate(positions):
                np.add.at(self.data[k], pos, vals)

    def __len__(self):
        return self.k

    def combine(self, coefficients) -> sp.csr_matrix:
        c = np.asarray(coefficients, dtype=float)
        d = c[self.owner] * self.values if self.disjoint else c @ self.data
        return sp.csr_matrix((d, self.indices.copy(), self.indptr.copy()), shape=self.shape)
