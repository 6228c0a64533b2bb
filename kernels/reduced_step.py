"""One generalised-alpha Newton step of the reduced structure in one thread (solvers/reduced_kernel.py).

The equations, unknowns and arrays are those of ``solvers/reduced_fast.py`` (docs/reduced-step.md):
hub-axes invariants S_kl (as rows kl n + a of a (9n, n) array), B0 (9, n), Sbar (3, n), the
unit-load Kg U_k ((12n, n)), M, K, D (n, n) and the rigid constants (mass, I_h, J00, s_c).  The
kernel runs the whole modified-Newton loop of one step: predictor, mid-state, residual, the dense
tangent and its inverse (Gauss-Jordan with partial pivoting) when asked, the correction and the
displacement-scaled convergence test, and writes the converged positions, velocities,
accelerations and attitude.  The arithmetic is float64 throughout; launch dim = 1.

Packed inputs: ``rig`` = [mass, I_h (9), J00 (9), s_c (3)]; ``prm`` = [alpha_m, alpha_f, gamma, beta,
h, tol, floor, L, k_p, k_d, max|q_n|, L |dtheta| (prescribed)]; ``ipr`` = [nr, n, has U, has Kt,
has PD, max_iter, fresh tangent, has f_ext]; ``att`` = [A_n (9), A_f (9), w_f (3), w'_f (3) (the
prescribed profile at t_f), A_t (9), w_t (3) (the PD target at t_f)], matrices row-major.
Scratch ``V`` (10, N): x1, v1, x_f, v_f, a_m, a1, r, da, the predictors of x and v; ``SM`` (8, 12)
small sums; ``F`` (4, n): f and M_wf; ``T`` (N, 2N).  Outputs: V[0], V[1], V[5] (x, v, a at t + h),
``out_f`` = [A_{n+1} (9), last change], ``out_i`` = [iterations, status (1 converged, 2 residual not
finite, 3 not converged), tangent inverted (1/0)].
"""
import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def expm3(x: wp.float64, y: wp.float64, z: wp.float64):
    """exp(skew((x, y, z))) by Rodrigues' formula (1 + K + K^2/2 below |v| = 1e-8)."""
    th2 = x * x + y * y + z * z
    a = wp.float64(1.0)
    b = wp.float64(0.5)
    if th2 >= wp.float64(1e-16):
        th = wp.sqrt(th2)
        a = wp.sin(th) / th
        b = (wp.float64(1.0) - wp.cos(th)) / th2
    one = wp.float64(1.0)
    return wp.mat33d(one - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y,
                     b * x * y + a * z, one - b * (x * x + z * z), b * y * z - a * x,
                     b * x * z - a * y, b * y * z + a * x, one - b * (x * x + y * y))


@wp.func
def log3(R: wp.mat33d):
    """The rotation vector of R (|phi| <= pi), through the quaternion (Shepperd), as rotations.matrix_to_rotvec."""
    one = wp.float64(1.0)
    quarter = wp.float64(0.25)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    qx = wp.float64(0.0)
    qy = wp.float64(0.0)
    qz = wp.float64(0.0)
    qw = wp.float64(0.0)
    if tr >= R[0, 0] and tr >= R[1, 1] and tr >= R[2, 2]:
        qw = wp.float64(0.5) * wp.sqrt(one + tr)
        qx = quarter * (R[2, 1] - R[1, 2]) / qw
        qy = quarter * (R[0, 2] - R[2, 0]) / qw
        qz = quarter * (R[1, 0] - R[0, 1]) / qw
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        qx = wp.float64(0.5) * wp.sqrt(one + wp.float64(2.0) * R[0, 0] - tr)
        qy = quarter * (R[0, 1] + R[1, 0]) / qx
        qz = quarter * (R[0, 2] + R[2, 0]) / qx
        qw = quarter * (R[2, 1] - R[1, 2]) / qx
    elif R[1, 1] >= R[2, 2]:
        qy = wp.float64(0.5) * wp.sqrt(one + wp.float64(2.0) * R[1, 1] - tr)
        qx = quarter * (R[0, 1] + R[1, 0]) / qy
        qz = quarter * (R[1, 2] + R[2, 1]) / qy
        qw = quarter * (R[0, 2] - R[2, 0]) / qy
    else:
        qz = wp.float64(0.5) * wp.sqrt(one + wp.float64(2.0) * R[2, 2] - tr)
        qx = quarter * (R[0, 2] + R[2, 0]) / qz
        qy = quarter * (R[1, 2] + R[2, 1]) / qz
        qw = quarter * (R[1, 0] - R[0, 1]) / qz
    nq = wp.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    sg = one / nq
    if qw < wp.float64(0.0):
        sg = -sg
    v = wp.vec3d(qx * sg, qy * sg, qz * sg)
    s = wp.length(v)
    if s < wp.float64(1e-12):
        return wp.float64(2.0) * v
    return (wp.float64(2.0) * wp.atan2(s, qw * sg) / s) * v


@wp.func
def mat_at(a: wp.array(dtype=wp.float64), o: int):
    return wp.mat33d(a[o], a[o + 1], a[o + 2], a[o + 3], a[o + 4], a[o + 5], a[o + 6], a[o + 7], a[o + 8])


@wp.func
def mat_row(a: wp.array2d(dtype=wp.float64), r: int):
    return wp.mat33d(a[r, 0], a[r, 1], a[r, 2], a[r, 3], a[r, 4], a[r, 5], a[r, 6], a[r, 7], a[r, 8])


@wp.func
def vec_at(a: wp.array(dtype=wp.float64), o: int):
    return wp.vec3d(a[o], a[o + 1], a[o + 2])


@wp.func
def gauss_jordan(T: wp.array2d(dtype=wp.float64), Jinv: wp.array2d(dtype=wp.float64), N: int):
    """Jinv = inverse of T[:, :N] (T holds [J | 1] on entry), partial pivoting by rows."""
    for col in range(N):
        piv = col
        big = wp.abs(T[col, col])
        for i in range(col + 1, N):
            if wp.abs(T[i, col]) > big:
                big = wp.abs(T[i, col])
                piv = i
        if piv != col:
            for j in range(2 * N):
                tmp = T[col, j]
                T[col, j] = T[piv, j]
                T[piv, j] = tmp
        inv = wp.float64(1.0) / T[col, col]
        for j in range(2 * N):
            T[col, j] = T[col, j] * inv
        for i in range(N):
            if i != col:
                fct = T[i, col]
                if fct != wp.float64(0.0):
                    for j in range(2 * N):
                        T[i, j] = T[i, j] - fct * T[col, j]
    for i in range(N):
        for j in range(N):
            Jinv[i, j] = T[i, N + j]


@wp.kernel
def reduced_step_kernel(
    S9: wp.array2d(dtype=wp.float64), B0: wp.array2d(dtype=wp.float64), Sbar: wp.array2d(dtype=wp.float64),
    U: wp.array2d(dtype=wp.float64), M: wp.array2d(dtype=wp.float64), K: wp.array2d(dtype=wp.float64),
    D: wp.array2d(dtype=wp.float64), rig: wp.array(dtype=wp.float64), prm: wp.array(dtype=wp.float64),
    ipr: wp.array(dtype=wp.int32), xn: wp.array(dtype=wp.float64), vn: wp.array(dtype=wp.float64),
    an: wp.array(dtype=wp.float64), att: wp.array(dtype=wp.float64), fext: wp.array(dtype=wp.float64),
    Kt: wp.array2d(dtype=wp.float64), V: wp.array2d(dtype=wp.float64), B: wp.array2d(dtype=wp.float64),
    SM: wp.array2d(dtype=wp.float64), F: wp.array2d(dtype=wp.float64), T: wp.array2d(dtype=wp.float64),
    Jinv: wp.array2d(dtype=wp.float64), out_f: wp.array(dtype=wp.float64), out_i: wp.array(dtype=wp.int32),
):
    nr = int(ipr[0])
    n = int(ipr[1])
    has_u = int(ipr[2])
    has_kt = int(ipr[3])
    has_pd = int(ipr[4])
    max_iter = int(ipr[5])
    fresh = int(ipr[6])
    has_fext = int(ipr[7])
    N = nr + n
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    two = wp.float64(2.0)
    am = prm[0]
    af = prm[1]
    g = prm[2]
    bb = prm[3]
    h = prm[4]
    tol = prm[5]
    floor = prm[6]
    length = prm[7]
    kp = prm[8]
    kd = prm[9]
    qn_max = prm[10]
    d_rot = prm[11]
    bh2 = bb * h * h
    gh = g * h
    for i in range(N):
        V[8, i] = xn[i] + h * vn[i] + h * h * (wp.float64(0.5) - bb) * an[i]
        V[9, i] = vn[i] + h * (one - g) * an[i]
        V[5, i] = an[i]
    An = mat_at(att, 0)
    mass = rig[0]
    Ih = mat_at(rig, 1)
    J00 = mat_at(rig, 10)
    s_c = vec_at(rig, 19)
    Id = wp.identity(n=3, dtype=wp.float64)
    status = int(3)
    its = int(0)
    change = zero
    factored = int(0)
    for it in range(max_iter):
        its = it + 1
        for i in range(N):
            x1 = V[8, i] + bh2 * V[5, i]
            v1 = V[9, i] + gh * V[5, i]
            V[0, i] = x1
            V[1, i] = v1
            V[2, i] = (one - af) * x1 + af * xn[i]
            V[3, i] = (one - af) * v1 + af * vn[i]
            V[4, i] = (one - am) * V[5, i] + am * an[i]
        Af = mat_at(att, 9)
        w = vec_at(att, 18)
        wd = vec_at(att, 21)
        a_h = wp.vec3d(zero, zero, zero)
        if nr > 0:
            Af = An * expm3((one - af) * V[0, 3], (one - af) * V[0, 4], (one - af) * V[0, 5])
            w = wp.vec3d(V[3, 3], V[3, 4], V[3, 5])
            wd = wp.vec3d(V[4, 3], V[4, 4], V[4, 5])
            a_h = wp.transpose(Af) * wp.vec3d(V[4, 0], V[4, 1], V[4, 2])
        # B = B0 + S q, with P0_kl = B0_kl . q, Qm_kl = q^T S_kl q, G_kl = B_kl . q'
        for kl in range(9):
            p0 = zero
            qm = zero
            gg = zero
            for a in range(n):
                s = zero
                for c in range(n):
                    s += S9[kl * n + a, c] * V[2, nr + c]
                bv = B0[kl, a] + s
                B[kl, a] = bv
                p0 += B0[kl, a] * V[2, nr + a]
                qm += s * V[2, nr + a]
                gg += bv * V[3, nr + a]
            SM[0, kl] = p0
            SM[1, kl] = qm
            SM[2, kl] = gg
        W = wp.outer(w, w) - wp.dot(w, w) * Id
        Om = wp.skew(w)
        for k in range(9):
            SM[3, k] = W[k // 3, k % 3]
        SM[4, 0] = a_h[0]
        SM[4, 1] = a_h[1]
        SM[4, 2] = a_h[2]
        SM[4, 3] = wd[0]
        SM[4, 4] = wd[1]
        SM[4, 5] = wd[2]
        SM[4, 6] = W[0, 0]
        SM[4, 7] = W[1, 1]
        SM[4, 8] = W[2, 2]
        SM[4, 9] = W[0, 1]
        SM[4, 10] = W[0, 2]
        SM[4, 11] = W[1, 2]
        # elastic forces f = f_ext - D q' - K q - Kt q - Kg q - f_cf - f_cor, and M_wf = eps : B
        for a in range(n):
            fa = zero
            if has_fext != 0:
                fa = fext[a]
            for c in range(n):
                qc = V[2, nr + c]
                qdc = V[3, nr + c]
                cs = (Om[0, 1] * S9[1 * n + a, c] + Om[0, 2] * S9[2 * n + a, c] + Om[1, 0] * S9[3 * n + a, c]
                      + Om[1, 2] * S9[5 * n + a, c] + Om[2, 0] * S9[6 * n + a, c] + Om[2, 1] * S9[7 * n + a, c])
                fa -= D[a, c] * qdc + K[a, c] * qc + two * cs * qdc
                if has_kt != 0:
                    fa -= Kt[a, c] * qc
                if has_u != 0:
                    us = zero
                    for k in range(12):
                        us += SM[4, k] * U[k * n + a, c]
                    fa -= us * qc
            for kl in range(9):
                fa -= SM[3, kl] * B[kl, a]
            F[0, a] = fa
            F[1, a] = B[7, a] - B[5, a]
            F[2, a] = B[2, a] - B[6, a]
            F[3, a] = B[3, a] - B[1, a]
        S = s_c
        I = Ih
        rsum = zero
        if nr > 0:
            Sbq = wp.vec3d(zero, zero, zero)
            Sbqd = wp.vec3d(zero, zero, zero)
            Sba = wp.vec3d(zero, zero, zero)
            Mwa = wp.vec3d(zero, zero, zero)
            for a in range(n):
                sb = wp.vec3d(Sbar[0, a], Sbar[1, a], Sbar[2, a])
                Sbq += sb * V[2, 6 + a]
                Sbqd += sb * V[3, 6 + a]
                Sba += sb * V[4, 6 + a]
                Mwa += wp.vec3d(F[1, a], F[2, a], F[3, a]) * V[4, 6 + a]
            S = s_c + Sbq
            P = wp.transpose(mat_row(SM, 0))
            J = J00 + P + wp.transpose(P) + mat_row(SM, 1)
            I = Ih + (J[0, 0] + J[1, 1] + J[2, 2]) * Id - J
            G = mat_row(SM, 2)
            tau = wp.vec3d(zero, zero, zero)
            if has_pd != 0:
                At = mat_at(att, 24)
                Rerr = wp.transpose(At) * Af
                tau = -kp * log3(Rerr) - kd * (w - wp.transpose(Rerr) * vec_at(att, 33))
            Qw = -wp.cross(w, I * w) - two * ((G[0, 0] + G[1, 1] + G[2, 2]) * w - G * w) + tau
            QRh = -(W * S + two * wp.cross(w, Sbqd))
            r0 = mass * a_h - wp.cross(S, wd) + Sba - QRh
            r1 = wp.cross(S, a_h) + I * wd + Mwa - Qw
            for k in range(3):
                V[6, k] = r0[k]
                V[6, 3 + k] = r1[k]
                rsum += r0[k] + r1[k]
        for a in range(n):
            ra = -F[0, a] + F[1, a] * wd[0] + F[2, a] * wd[1] + F[3, a] * wd[2]
            for c in range(n):
                ra += M[a, c] * V[4, nr + c]
            if nr > 0:
                ra += Sbar[0, a] * a_h[0] + Sbar[1, a] * a_h[1] + Sbar[2, a] * a_h[2]
            V[6, nr + a] = ra
            rsum += ra
        if not wp.isfinite(rsum):
            status = 2
            break
        if fresh != 0 and it == 0:
            # the tangent (1 - am) M + (1 - af)(gamma h C_t + beta h^2 K_t), rigid border at A = 1
            for i in range(N):
                for j in range(2 * N):
                    T[i, j] = zero
                T[i, N + i] = one
            for a in range(n):
                for c in range(n):
                    ks = zero
                    for kl in range(9):
                        ks += SM[3, kl] * S9[kl * n + a, c]
                    ct = D[a, c] + two * (Om[0, 1] * S9[1 * n + a, c] + Om[0, 2] * S9[2 * n + a, c]
                                          + Om[1, 0] * S9[3 * n + a, c] + Om[1, 2] * S9[5 * n + a, c]
                                          + Om[2, 0] * S9[6 * n + a, c] + Om[2, 1] * S9[7 * n + a, c])
                    kt = K[a, c] + ks
                    if has_u != 0:
                        for k in range(12):
                            kt += SM[4, k] * U[k * n + a, c]
                    if has_kt != 0:
                        kt += Kt[a, c]
                    T[nr + a, nr + c] = (one - am) * M[a, c] + (one - af) * (gh * ct + bh2 * kt)
            if nr > 0:
                St = wp.skew(S)
                gyro = Om * I - wp.skew(I * w)
                Jww = (one - am) * I + (one - af) * (gh * (gyro + kd * Id) + bh2 * kp * Id)
                for i in range(3):
                    for j in range(3):
                        T[i, j] = (one - am) * mass * Id[i, j]
                        T[i, 3 + j] = -(one - am) * St[i, j]
                        T[3 + i, j] = (one - am) * St[i, j]
                        T[3 + i, 3 + j] = Jww[i, j]
                for a in range(n):
                    for i in range(3):
                        T[i, 6 + a] = (one - am) * Sbar[i, a]
                        T[6 + a, i] = (one - am) * Sbar[i, a]
                        T[3 + i, 6 + a] = (one - am) * F[1 + i, a]
                        T[6 + a, 3 + i] = (one - am) * F[1 + i, a]
            gauss_jordan(T, Jinv, N)
            factored = 1
        # the correction da = -J^-1 r (translational rows back to inertial axes)
        for i in range(N):
            s = zero
            for j in range(N):
                s += Jinv[i, j] * V[6, j]
            V[7, i] = -s
        dq = zero
        xq = zero
        for a in range(n):
            dq = wp.max(dq, wp.abs(V[7, nr + a]))
            xq = wp.max(xq, wp.abs(V[0, nr + a]))
        scale = wp.max(qn_max, xq)
        if nr > 0:
            dR = Af * wp.vec3d(V[7, 0], V[7, 1], V[7, 2])
            V[7, 0] = dR[0]
            V[7, 1] = dR[1]
            V[7, 2] = dR[2]
            dw = wp.max(wp.abs(V[7, 3]), wp.max(wp.abs(V[7, 4]), wp.abs(V[7, 5])))
            dr = wp.max(wp.abs(dR[0]), wp.max(wp.abs(dR[1]), wp.abs(dR[2])))
            change = bh2 * wp.max(dq, wp.max(dw * length, dr))
            dth = wp.vec3d(V[0, 3], V[0, 4], V[0, 5])
            mv = wp.vec3d(V[0, 0] - xn[0], V[0, 1] - xn[1], V[0, 2] - xn[2])
            scale = wp.max(scale, wp.max(length * wp.length(dth), wp.length(mv)))
        else:
            change = bh2 * dq
            scale = wp.max(scale, d_rot)
        for i in range(N):
            V[5, i] = V[5, i] + V[7, i]
        if change <= tol * scale + floor:
            for i in range(N):
                V[0, i] = V[0, i] + bh2 * V[7, i]
                V[1, i] = V[1, i] + gh * V[7, i]
            if nr > 0:
                A1 = An * expm3(V[0, 3], V[0, 4], V[0, 5])
                for k in range(9):
                    out_f[k] = A1[k // 3, k % 3]
            status = 1
            break
    out_f[9] = change
    out_i[0] = its
    out_i[1] = status
    out_i[2] = factored
