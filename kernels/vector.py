"""Vector kernels of the device-resident thermal Newton step (one dof or one nonzero per thread).

All float64; used by ``thermoflex_warp/solvers/thermal_krylov.py`` on "cpu" and "cuda:0" alike.
The step's scalars come in one device array ``coef`` (:data:`COEF`), not as kernel arguments, so
that a captured CUDA graph of the Newton iteration serves every step (a run's step sizes differ in
their last bits: t_{k+1} - t_k of the absolute grid).
"""
import warp as wp

wp.set_module_options({"enable_backward": False})

#: the entries of ``coef``: dt, alpha_m, alpha_f, gamma, alpha_f gamma dt, gamma dt
COEF = ("dt", "alpha_m", "alpha_f", "gamma", "af_g_dt", "g_dt")


@wp.kernel
def alpha_states_kernel(
    T_n: wp.array(dtype=wp.float64), V_n: wp.array(dtype=wp.float64), V1: wp.array(dtype=wp.float64),
    coef: wp.array(dtype=wp.float64), T_af: wp.array(dtype=wp.float64), V_am: wp.array(dtype=wp.float64),
):
    """T_{n+af} = T_n + af dt ((1 - g) V_n + g V_{n+1});  V_{n+am} = V_n + am (V_{n+1} - V_n)."""
    i = wp.tid()
    one = wp.float64(1.0)
    dt, alpha_m, alpha_f, gamma = coef[0], coef[1], coef[2], coef[3]
    T_af[i] = T_n[i] + alpha_f * dt * ((one - gamma) * V_n[i] + gamma * V1[i])
    V_am[i] = V_n[i] + alpha_m * (V1[i] - V_n[i])


@wp.kernel
def newton_rhs_kernel(
    R: wp.array(dtype=wp.float64), r_rad: wp.array(dtype=wp.float64), f_root: wp.array(dtype=wp.float64),
    b: wp.array(dtype=wp.float64), bad: wp.array(dtype=wp.int32),
):
    """b = -(R + r_rad - f_root), R holding C V_am + K T_af; flags a non-finite residual."""
    i = wp.tid()
    v = R[i] + r_rad[i] - f_root[i]
    b[i] = -v
    if not wp.isfinite(v):
        bad[0] = 1


@wp.kernel
def newton_values_kernel(
    C: wp.array(dtype=wp.float64), K: wp.array(dtype=wp.float64), J: wp.array(dtype=wp.float64),
    coef: wp.array(dtype=wp.float64), out: wp.array(dtype=wp.float64),
):
    """Nonzeros of the Newton matrix cm C + ck (K + J) on the common pattern (cm = alpha_m,
    ck = alpha_f gamma dt)."""
    k = wp.tid()
    cm, ck = coef[1], coef[4]
    out[k] = cm * C[k] + ck * (K[k] + J[k])


@wp.kernel
def update_change_kernel(
    V1: wp.array(dtype=wp.float64), dV: wp.array(dtype=wp.float64), scale: wp.array(dtype=wp.float64),
    coef: wp.array(dtype=wp.float64), change: wp.array(dtype=wp.float64), bad: wp.array(dtype=wp.int32),
    stride: int,
):
    """V1 += dV and change = max |scale gamma dt dV| (max is order-independent: deterministic).  Launched
    on P = :func:`max_threads` (n) threads (``stride``), thread t taking the entries t, t + P, ...: one
    atomic a thread instead of one an entry (on one address they serialise)."""
    t = wp.tid()
    factor = coef[5]
    m = wp.float64(0.0)
    for i in range(t, V1.shape[0], stride):
        V1[i] = V1[i] + dV[i]
        c = wp.abs(scale[i] * factor * dV[i])
        if wp.isfinite(c):
            m = wp.max(m, c)
        else:
            bad[0] = 1
    wp.atomic_max(change, 0, m)


@wp.kernel
def abs_max_kernel(x: wp.array(dtype=wp.float64), scale: wp.array(dtype=wp.float64), out: wp.array(dtype=wp.float64),
                   stride: int):
    """out[0] = max(out[0], max |scale x|), on max_threads(n) threads (as update_change_kernel)."""
    t = wp.tid()
    m = wp.float64(0.0)
    for i in range(t, x.shape[0], stride):
        m = wp.max(m, wp.abs(scale[i] * x[i]))
    wp.atomic_max(out, 0, m)


@wp.kernel
def status_kernel(change: wp.array(dtype=wp.float64), bad: wp.array(dtype=wp.int32), iterations: wp.array(dtype=wp.int32),
                  out: wp.array(dtype=wp.float64)):
    """out = (change, non-finite flag, CG iterations): one host read per Newton iteration."""
    out[0] = change[0]
    out[1] = wp.float64(bad[0])
    out[2] = wp.float64(iterations[0])


@wp.kernel
def pass_change_kernel(T1: wp.array(dtype=wp.float64), T0: wp.array(dtype=wp.float64),
                       scale: wp.array(dtype=wp.float64), out: wp.array(dtype=wp.float64), stride: int):
    """out[0] = max |scale (T1 - T0)|, out[1] = max |scale T1| (a non-finite value counts as +inf:
    the caller, thermal_krylov.pass_change, turns that into NaN, which fails every test); on
    max_threads(n) threads (as update_change_kernel)."""
    t = wp.tid()
    inf = wp.float64(wp.inf)
    md = wp.float64(0.0)
    ma = wp.float64(0.0)
    for i in range(t, T1.shape[0], stride):
        d = wp.abs(scale[i] * (T1[i] - T0[i]))
        a = wp.abs(scale[i] * T1[i])
        if not wp.isfinite(d):
            d = inf
        if not wp.isfinite(a):
            a = inf
        md = wp.max(md, d)
        ma = wp.max(ma, a)
    wp.atomic_max(out, 0, md)
    wp.atomic_max(out, 1, ma)


#: threads of the max reductions (update_change_kernel, abs_max_kernel, pass_change_kernel)
MAX_THREADS = 16384


def max_threads(n: int) -> int:
    return int(max(1, min(n, MAX_THREADS)))


@wp.kernel
def lerp_kernel(a: wp.array(dtype=wp.float64), b: wp.array(dtype=wp.float64), w: wp.float64,
                out: wp.array(dtype=wp.float64)):
    """out = a + w (b - a)."""
    i = wp.tid()
    out[i] = a[i] + w * (b[i] - a[i])


@wp.kernel
def final_state_kernel(
    T_n: wp.array(dtype=wp.float64), V_n: wp.array(dtype=wp.float64), V1: wp.array(dtype=wp.float64),
    dt: wp.float64, gamma: wp.float64, T1: wp.array(dtype=wp.float64),
):
    """T_{n+1} = T_n + dt ((1 - g) V_n + g V_{n+1})."""
    i = wp.tid()
    T1[i] = T_n[i] + dt * ((wp.float64(1.0) - gamma) * V_n[i] + gamma * V1[i])


@wp.kernel
def inverse_diagonal_kernel(values: wp.array(dtype=wp.float64), diag_index: wp.array(dtype=wp.int32),
                            out: wp.array(dtype=wp.float64)):
    """Jacobi preconditioner 1 / A_ii (A_ii > 0 for the SPD thermal Newton matrix)."""
    i = wp.tid()
    out[i] = wp.float64(1.0) / values[diag_index[i]]


@wp.kernel
def diagonal_apply_kernel(x: wp.array(dtype=wp.float64), y: wp.array(dtype=wp.float64),
                          z: wp.array(dtype=wp.float64), d: wp.array(dtype=wp.float64),
                          alpha: wp.float64, beta: wp.float64):
    """z = alpha D x + beta y (the LinearOperator matvec convention of warp.optim.linear)."""
    i = wp.tid()
    z[i] = alpha * d[i] * x[i] + beta * y[i]
