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
