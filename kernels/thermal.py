"""Plate thermal element kernels: T(x, y, z) = T0 + z T1 on bilinear rectangles.

Weak form per element (N bilinear, test v = N_i), DESIGN.md section 2 (Temperature):

    eq T0:  int rho c h N_i dT0/dt + k h grad N_i . grad T0 - N_i (q_in,top + q_in,bot)
    eq T1:  int rho c h^3/12 N_i dT1/dt + k h^3/12 grad N_i . grad T1 + k_z h N_i T1
                - N_i (h/2) (q_in,top - q_in,bot)
    q_in,face = q_absorbed,face - eps_face sigma T_face^4,  T_top/bot = T0 +/- (h/2) T1

plus the root-edge conductance G [W/(m K)] on T0 along x = 0: int_root G N_i (T0 - T_hub) ds.
Element dof order: (T0, T1) at corner 0, 1, 2, 3 -> local index 2 k + field.
"""
import warp as wp

from ..constants import SIGMA  # Stefan-Boltzmann [W/(m^2 K^4)]
from . import shape

wp.set_module_options({"enable_backward": False})


@wp.struct
class ThermalProps:
    a: wp.float64           # element size along x [m]
    b: wp.float64           # element size along y [m]
    h: wp.float64           # thickness [m]
    rho_c: wp.float64       # rho * c [J/(m^3 K)]
    k: wp.float64           # in-plane conductivity [W/(m K)]
    k_z: wp.float64         # through-thickness conductivity [W/(m K)]
    eps_top: wp.float64
    eps_bottom: wp.float64
    root_conductance: wp.float64  # G [W/(m K)] per unit root length
    hub_temperature: wp.float64   # [K]
    nx: int                 # elements along the span (root elements: e % nx == 0)


@wp.kernel
def constant_matrices_kernel(
    qp: wp.array2d(dtype=wp.float64),
    qw: wp.array(dtype=wp.float64),
    p: ThermalProps,
    C: wp.array3d(dtype=wp.float64),
    K: wp.array3d(dtype=wp.float64),
    f: wp.array2d(dtype=wp.float64),
):
    """Capacity C, linear conduction K (with k_z and root conductance) and root load f."""
    e = wp.tid()
    area = p.a * p.b
    h3 = p.h * p.h * p.h / wp.float64(12.0)
    for i in range(8):
        f[e, i] = wp.float64(0.0)
        for j in range(8):
            C[e, i, j] = wp.float64(0.0)
            K[e, i, j] = wp.float64(0.0)
    for q in range(qp.shape[0]):
        s = qp[q, 0]
        t = qp[q, 1]
        w = qw[q] * area
        for i in range(4):
            Ni = shape.bilinear(s, t, i)
            gxi = shape.bilinear_ds(s, t, i) / p.a
            gyi = shape.bilinear_dt(s, t, i) / p.b
            for j in range(4):
                Nj = shape.bilinear(s, t, j)
                gxj = shape.bilinear_ds(s, t, j) / p.a
                gyj = shape.bilinear_dt(s, t, j) / p.b
                mm = w * Ni * Nj
                gg = w * (gxi * gxj + gyi * gyj)
                C[e, 2 * i, 2 * j] = C[e, 2 * i, 2 * j] + p.rho_c * p.h * mm
                C[e, 2 * i + 1, 2 * j + 1] = C[e, 2 * i + 1, 2 * j + 1] + p.rho_c * h3 * mm
                K[e, 2 * i, 2 * j] = K[e, 2 * i, 2 * j] + p.k * p.h * gg
                K[e, 2 * i + 1, 2 * j + 1] = K[e, 2 * i + 1, 2 * j + 1] + p.k * h3 * gg + p.k_z * p.h * mm
    if e % p.nx == 0 and p.root_conductance > wp.float64(0.0):
        # edge s = 0 (corners 0 and 3), two-point Gauss along t
        g = wp.float64(0.5) / wp.sqrt(wp.float64(3.0))
        for q in range(2):
            t = wp.float64(0.5) - g
            if q == 1:
                t = wp.float64(0.5) + g
            w = wp.float64(0.5) * p.b * p.root_conductance
            for i in range(4):
                Ni = shape.bilinear(wp.float64(0.0), t, i)
                f[e, 2 * i] = f[e, 2 * i] + w * Ni * p.hub_temperature
                for j in range(4):
                    Nj = shape.bilinear(wp.float64(0.0), t, j)
                    K[e, 2 * i, 2 * j] = K[e, 2 * i, 2 * j] + w * Ni * Nj


@wp.kernel
def radiation_kernel(
    conn: wp.array2d(dtype=wp.int32),
    T: wp.array(dtype=wp.float64),
    flux: wp.array3d(dtype=wp.float64),
    qp: wp.array2d(dtype=wp.float64),
    qw: wp.array(dtype=wp.float64),
    p: ThermalProps,
    r: wp.array2d(dtype=wp.float64),
    J: wp.array3d(dtype=wp.float64),
):
    """Element residual of the face heat balance -int N_i (..q_in..) and its tangent d r / d T."""
    e = wp.tid()
    sigma = wp.float64(SIGMA)
    hh = wp.float64(0.5) * p.h
    area = p.a * p.b
    for i in range(8):
        r[e, i] = wp.float64(0.0)
        for j in range(8):
            J[e, i, j] = wp.float64(0.0)
    for q in range(qp.shape[0]):
        s = qp[q, 0]
        t = qp[q, 1]
        w = qw[q] * area
        Tq = shape.thermal_at(conn, T, e, s, t)
        T0 = Tq[0]
        T1 = Tq[1]
        Tt = T0 + hh * T1
        Tb = T0 - hh * T1
        qa_t = flux[0, q, e] + flux[2, q, e] + flux[4, q, e]
        qa_b = flux[1, q, e] + flux[3, q, e] + flux[5, q, e]
        et3 = p.eps_top * sigma * Tt * Tt * Tt
        eb3 = p.eps_bottom * sigma * Tb * Tb * Tb
        qin_t = qa_t - et3 * Tt
        qin_b = qa_b - eb3 * Tb
        g0 = -(qin_t + qin_b)          # integrand of eq T0
        g1 = -hh * (qin_t - qin_b)     # integrand of eq T1
        # tangents of the integrands (radiation only; absorbed fluxes do not depend on T)
        d00 = wp.float64(4.0) * (et3 + eb3)
        d01 = wp.float64(4.0) * hh * (et3 - eb3)
        d11 = wp.float64(4.0) * hh * hh * (et3 + eb3)
        for i in range(4):
            Ni = shape.bilinear(s, t, i)
            r[e, 2 * i] = r[e, 2 * i] + w * Ni * g0
            r[e, 2 * i + 1] = r[e, 2 * i + 1] + w * Ni * g1
            for j in range(4):
                m = w * Ni * shape.bilinear(s, t, j)
                J[e, 2 * i, 2 * j] = J[e, 2 * i, 2 * j] + m * d00
                J[e, 2 * i, 2 * j + 1] = J[e, 2 * i, 2 * j + 1] + m * d01
                J[e, 2 * i + 1, 2 * j] = J[e, 2 * i + 1, 2 * j] + m * d01
                J[e, 2 * i + 1, 2 * j + 1] = J[e, 2 * i + 1, 2 * j + 1] + m * d11


def launch_constant(qp, qw, props, C, K, f, device):
    wp.launch(constant_matrices_kernel, dim=C.shape[0], inputs=[qp, qw, props, C, K, f], device=device)


def launch_radiation(conn, T, flux, qp, qw, props, r, J, device):
    wp.launch(radiation_kernel, dim=conn.shape[0], inputs=[conn, T, flux, qp, qw, props, r, J], device=device)
