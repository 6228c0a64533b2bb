"""Vector kernels of the geometric multigrid (``thermoflex_warp/fe/multigrid.py``): one node
(a ``vec6d`` of its six structural dofs w, w_x, w_y, w_xy, u, v) per thread, float64."""
import warp as wp

wp.set_module_options({"enable_backward": False})

#: 6 x 6 nodal block and 6-vector of the structural dofs
mat66d = wp.types.matrix(shape=(6, 6), dtype=wp.float64)
vec6d = wp.types.vector(length=6, dtype=wp.float64)


@wp.kernel
def axpy_kernel(x: wp.array(dtype=vec6d), y: wp.array(dtype=vec6d), alpha: wp.float64):
    """y += alpha x."""
    i = wp.tid()
    y[i] = y[i] + alpha * x[i]


@wp.kernel
def xpby_kernel(x: wp.array(dtype=vec6d), y: wp.array(dtype=vec6d), beta: wp.float64):
    """y = x + beta y."""
    i = wp.tid()
    y[i] = x[i] + beta * y[i]


def axpy(x, y, alpha):
    """y += alpha x (vec6d arrays on one device)."""
    wp.launch(axpy_kernel, dim=x.shape[0], inputs=[x, y, wp.float64(alpha)], device=x.device)


def xpby(x, y, beta):
    """y = x + beta y."""
    wp.launch(xpby_kernel, dim=x.shape[0], inputs=[x, y, wp.float64(beta)], device=x.device)


@wp.kernel
def lincomb_kernel(a: wp.array(dtype=vec6d), y: wp.array(dtype=vec6d), z: wp.array(dtype=vec6d),
                   alpha: wp.float64, beta: wp.float64):
    """z = alpha a + beta y (z may be y)."""
    i = wp.tid()
    z[i] = alpha * a[i] + beta * y[i]


def lincomb(a, y, z, alpha, beta):
    """z = alpha a + beta y."""
    wp.launch(lincomb_kernel, dim=a.shape[0], inputs=[a, y, z, wp.float64(alpha), wp.float64(beta)],
              device=a.device)


@wp.kernel
def scale_kernel(x: wp.array(dtype=vec6d), alpha: wp.float64):
    """x *= alpha."""
    i = wp.tid()
    x[i] = alpha * x[i]


def scale(x, alpha):
    """x *= alpha."""
    wp.launch(scale_kernel, dim=x.shape[0], inputs=[x, wp.float64(alpha)], device=x.device)
