"""Fixed sparsity patterns and gather maps: element blocks -> SciPy CSR values.

The pattern of a mesh is built once (:class:`FixedPattern`); every later assembly only
refreshes the values by the deterministic gather kernel of ``kernels/assembly.py``.
"""
import numpy as np
import scipy.sparse as sp
import warp as wp

from ..kernels import assembly as kasm
from ..timing import timed
from ..warp_setup import host_copy


def _gather_map(target: np.ndarray, n_out: int):
    """Offsets and source indices such that out[i] = sum(values[source[offsets[i]:offsets[i+1]]])."""
    order = np.argsort(target, kind="stable")
    counts = np.bincount(target, minlength=n_out)
    offsets = np.zeros(n_out + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    return offsets.astype(np.int32), order.astype(np.int32)


def _entry_maps(elem_dofs: np.ndarray, n_dofs: int):
    """(indices, indptr, gather offsets, gather source) of :class:`FixedPattern` for any dof lists:
    the unique (row, column) keys of all ne nd^2 element entries and a stable sort of them."""
    nd = elem_dofs.shape[1]
    rows = np.repeat(elem_dofs, nd, axis=1).ravel()
    cols = np.tile(elem_dofs, (1, nd)).ravel()
    uniq, inverse = np.unique(rows * n_dofs + cols, return_inverse=True)
    indices = (uniq % n_dofs).astype(np.int32)
    indptr = np.zeros(n_dofs + 1, dtype=np.int32)
    np.cumsum(np.bincount(uniq // n_dofs, minlength=n_dofs), out=indptr[1:])
    off, src = _gather_map(inverse.ravel(), uniq.size)
    return indices, indptr, off, src


def _node_block_size(elem_dofs: np.ndarray) -> int:
    """The largest B > 1 for which every element's dofs are whole node blocks, dof = B node + c in
    the order c = 0 .. B-1 (the plate's six, the thermal fields of a node); 1 if there is none."""
    ne, nd = elem_dofs.shape
    for B in range(nd // 2, 1, -1):
        if nd % B:
            continue
        blocks = elem_dofs.reshape(ne, nd // B, B)
        if np.all(blocks[..., 0] % B == 0) and np.array_equal(blocks - blocks[..., :1], np.broadcast_to(
                np.arange(B), blocks.shape)):
            return B
    return 1


def _node_block_maps(elem_dofs: np.ndarray, n_dofs: int):
    """(indices, indptr, gather offsets, gather source) of :class:`FixedPattern` from the node-level
    pattern, for dofs in whole node blocks (:func:`_node_block_size`): the same arrays as
    :func:`_entry_maps`, whose np.unique and stable argsort over all ne nd^2 entries sort 1e8 keys
    at 580x290 (11.9 s on this CPU), from one sort of the ne nn^2 node pairs and index arithmetic
    (5.3 s).  None otherwise.

    Why it is the same: the blocks are full (an element couples every dof of its nodes), so CSR row
    B I + a holds, for each node column J of node row I in order, the columns B J + 0 .. B J + B-1;
    and for one entry (a, b) of a node block the element contributions e nd^2 + (B i + a) nd +
    B j + b increase with the node-level ones e nn^2 + i nn + j, so the stable orders agree."""
    B = _node_block_size(elem_dofs)
    if B == 1 or n_dofs % B:
        return None
    ne, nd = elem_dofs.shape
    nn, NN = nd // B, n_dofs // B
    nodes = elem_dofs.reshape(ne, nn, B)[..., 0] // B
    key = (np.repeat(nodes, nn, axis=1) * NN + np.tile(nodes, (1, nn))).ravel()   # (e, i, j) node pairs
    uniq, inv = np.unique(key, return_inverse=True)
    inv = inv.ravel()
    brow, bcol = uniq // NN, uniq % NN                          # node block k: (I, J)
    nptr = np.zeros(NN + 1, dtype=np.int64)
    np.cumsum(np.bincount(brow, minlength=NN), out=nptr[1:])
    deg = np.diff(nptr)
    nnz = uniq.size * B * B
    if nnz >= 2 ** 31 or ne * nd * nd >= 2 ** 31:
        return None
    a = np.arange(B)
    # CSR position of entry (a, b) of node block k
    kk = np.arange(uniq.size)
    i32 = np.int32                                              # halves the memory traffic of the scatters
    pos = ((B * B * nptr[brow] + B * (kk - nptr[brow])).astype(i32)[:, None, None]
           + (a[None, :] * B * deg[brow][:, None]).astype(i32)[:, :, None] + a.astype(i32)[None, None, :])
    indices = np.empty(nnz, dtype=np.int64)
    indices[pos] = (B * bcol)[:, None, None] + a[None, None, :]
    rows = np.arange(n_dofs)
    indptr = np.empty(n_dofs + 1, dtype=np.int64)
    indptr[:-1] = B * B * nptr[rows // B] + (rows % B) * B * deg[rows // B]
    indptr[-1] = nnz
    # gather: the node-level contributions of block k in stable order, expanded to its B x B entries
    order = np.argsort(inv, kind="stable")
    counts = np.bincount(inv, minlength=uniq.size)
    noff = np.zeros(uniq.size + 1, dtype=np.int64)
    np.cumsum(counts, out=noff[1:])
    cnt = np.empty(nnz, dtype=np.int64)
    cnt[pos] = np.broadcast_to(counts[:, None, None], pos.shape)
    off = np.zeros(nnz + 1, dtype=np.int64)
    np.cumsum(cnt, out=off[1:])
    e, rest = np.divmod(order, nn * nn)
    i, j = np.divmod(rest, nn)
    base = (e * nd * nd + B * i * nd + B * j).astype(i32)          # flat index of entry (0, 0) of the pair
    ku = inv[order]
    t = (np.arange(order.size) - noff[ku]).astype(i32)
    off = off.astype(i32)
    src = np.empty(int(off[-1]), dtype=i32)
    target = off[pos[ku]] + t[:, None, None]
    src[target] = base[:, None, None] + (a[None, :, None] * nd + a[None, None, :]).astype(i32)
    # the node-level gather itself: block k sums the B x B sub-blocks at base[noff[k]:noff[k+1]] (BlockGather)
    node = NodeMaps(B, brow.astype(i32), bcol.astype(i32), noff.astype(i32), base)
    return indices.astype(i32), indptr.astype(i32), off, src, node


class NodeMaps:
    """The node-level pattern of :func:`_node_block_maps`: block size B, the node blocks' (row, column)
    in row-major order, and per block the flat element index of entry (0, 0) of each of its
    contributions (``base[offsets[k]:offsets[k + 1]]``, in the gather's order)."""

    def __init__(self, B, rows, cols, offsets, base):
        self.B, self.rows, self.cols, self.offsets, self.base = B, rows, cols, offsets, base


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
        maps = _node_block_maps(elem_dofs, self.n_dofs)
        #: the node-level pattern (NodeMaps) where the dofs are whole node blocks, else None
        self.node_maps = None if maps is None else maps[4]
        self.indices, self.indptr, off, src = maps[:4] if maps is not None else _entry_maps(elem_dofs, self.n_dofs)
        self.nnz = int(self.indices.size)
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
            data = host_copy(self.matrix_values(elem_values))
        # copies of the pattern: SciPy may edit a matrix's index arrays in place (eliminate_zeros, sort)
        return sp.csr_matrix((data, self.indices.copy(), self.indptr.copy()), shape=(self.n_dofs, self.n_dofs))

    def vector(self, elem_values: wp.array) -> np.ndarray:
        """Assembled dof vector on the host from element vectors (ne*nd values)."""
        with timed("assembly"):
            return host_copy(self.vector_values(elem_values))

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
        self.block, self.nb, self.device = block, nb, device
        self.n_elements, self.nd = pattern.n_elements, pattern.nd
        node = pattern.node_maps
        if node is not None and node.B == block:
            # the node-level maps: one thread an entry sums its block's contributions, in the CSR
            # gather's order (_node_block_maps), from the node pairs' element positions (2.7e6 at
            # 580x290, against 9.7e7 entries a CSR-order map permuted here: 11 s on this CPU)
            self.nnzb = int(node.rows.size)
            self._node = (wp.array(node.offsets, dtype=wp.int32, device=device),
                          wp.array(node.base, dtype=wp.int32, device=device))
            self._brows = wp.array(node.rows, dtype=wp.int32, device=device)
            self._bcols = wp.array(node.cols, dtype=wp.int32, device=device)
            return
        self._node = None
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
        self.nnzb = int(ukeys.size)
        self._offsets = wp.array(new_off.astype(np.int32), dtype=wp.int32, device=device)
        self._source = wp.array(src[take], dtype=wp.int32, device=device)
        self._brows = wp.array((ukeys // nb).astype(np.int32), dtype=wp.int32, device=device)
        self._bcols = wp.array((ukeys % nb).astype(np.int32), dtype=wp.int32, device=device)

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
        if self._node is not None:
            kasm.launch_block_gather(*self._node, self.nd, self.block, flat, vals, self.device)
        else:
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
