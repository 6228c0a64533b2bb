"""Deterministic gather assembly: one sparse entry (or one dof) per thread.

Each output value is the sum of the element contributions listed for it, in a fixed
order (element index, then local position), so CPU and CUDA add in the same order and no
atomics are needed.
"""
import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def gather_sum_kernel(
    offsets: wp.array(dtype=wp.int32),
    source: wp.array(dtype=wp.int32),
    values: wp.array(dtype=wp.float64),
    out: wp.array(dtype=wp.float64),
):
    i = wp.tid()
    acc = wp.float64(0.0)
    for k in range(offsets[i], offsets[i + 1]):
        acc += values[source[k]]
    out[i] = acc


def launch_gather(offsets, source, values, out, device):
    wp.launch(gather_sum_kernel, dim=out.shape[0], inputs=[offsets, source, values, out], device=device)


@wp.kernel
def block_gather_sum_kernel(
    offsets: wp.array(dtype=wp.int32),
    base: wp.array(dtype=wp.int32),
    nd: int,
    B: int,
    values: wp.array(dtype=wp.float64),
    out: wp.array(dtype=wp.float64),
):
    """Entry (a, b) of node block k (out[k B^2 + a B + b], a BSR value): the sum of entry (a, b) of
    the element sub-blocks at base[offsets[k]:offsets[k + 1]] (flat element indices of their (0, 0)
    entry, nd the element's dofs), in that order."""
    i = wp.tid()
    k = i // (B * B)
    r = i - k * B * B
    shift = (r // B) * nd + r % B
    acc = wp.float64(0.0)
    for c in range(offsets[k], offsets[k + 1]):
        acc += values[base[c] + shift]
    out[i] = acc


def launch_block_gather(offsets, base, nd, B, values, out, device):
    wp.launch(block_gather_sum_kernel, dim=out.shape[0], inputs=[offsets, base, int(nd), int(B), values, out],
              device=device)
