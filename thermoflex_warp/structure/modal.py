"""Modal damping and modal initial states of the plates' clamped modes (docs/structure.md, 'Damping'
and 'Initial state').

Clamped mode i of a plate (``PlateFE.clamped_modes``: M-orthonormal, omega_i [rad/s]) is damped at
the ratio zeta_i on top of the Rayleigh damping by

    D_modal = sum_i 2 zeta_i omega_i (M phi_i)(M phi_i)^T        (free dofs of the plate)

so that phi_j^T D_modal phi_i = 2 zeta_i omega_i delta_ij: each listed mode, and no other, gets
zeta_i.  The reduced model's coordinates are these modes (M = I), so there it is the diagonal
2 zeta_i omega_i, added to its (dense, N x N) D.  The full model keeps it low rank, D_modal =
U diag(c) U^T with U = [M phi_i] (nf x k, dense) and c_i = 2 zeta_i omega_i: the vectors M phi_i
fill every bending dof, so adding U c U^T to the sparse D_ff would make the bending block of the
tangent dense (nf_b^2 entries, 0.3 M at 16 x 8, 4.7 M at 32 x 16, against ~40 per row) and
its SuperLU factor dense too; the tangent is instead factorised without it and the rank-k term
applied by the Woodbury identity (:meth:`ModalDamping.woodbury`), k extra solves per factorisation
and a k x k solve per application.
"""
import numpy as np

#: a mode whose tip-midpoint deflection is below this share of its largest tip-edge displacement
#: (torsion and other antisymmetric modes, in-plane modes) is scaled by that largest displacement
MIDPOINT_SHARE = 1e-6


def plate_modes(structure, i, count):
    """(omega [rad/s] (k,), modes (nf_i, k) in plate i's elastic coordinates, M-orthonormal) of the k =
    min(count, available) lowest clamped modes of plate i; cached on the structure."""
    cache = structure.__dict__.setdefault("_mode_cache", {})
    body = structure.bodies[i]
    if structure.n_modes > 0:                   # the reduced coordinates are the modes
        k = min(count, body.nf)
        return body.omega[:k], np.eye(body.nf)[:, :k]
    have = cache.get(i)
    if have is None or (have[0].size < count and have[2] < count):
        f, V = body.fe.clamped_modes(count)
        have = (2.0 * np.pi * f, V[body.fe.free], count)
        cache[i] = have
    k = min(count, have[0].size)
    return have[0][:k], have[1][:, :k]


class ModalDamping:
    """D_modal = U diag(c) U^T of the full model (free dofs of all plates), kept low rank."""

    def __init__(self, structure, ratios):
        cols, coef = [], []
        for i, b in enumerate(structure.bodies):
            omega, Phi = plate_modes(structure, i, len(ratios))
            off = structure.offsets[i]
            for j in range(omega.size):
                u = np.zeros(structure.nf)
                u[off:off + b.nf] = b.M @ Phi[:, j]
                cols.append(u)
                coef.append(2.0 * ratios[j] * omega[j])
        self.U = np.array(cols).T.reshape(structure.nf, len(cols))
        self.c = np.array(coef, dtype=float)

    def force(self, qd):
        """D_modal q' [N]."""
        return self.U @ (self.c * (self.U.T @ qd))

    def dense(self):
        return (self.U * self.c) @ self.U.T

    def woodbury(self, solve, scale):
        """x = (J + scale U diag(c) U^T)^-1 b from ``solve`` (b -> J^-1 b, one vector or columns):
        (J + U C U^T)^-1 = J^-1 - J^-1 U (I + C U^T J^-1 U)^-1 C U^T J^-1 (C may be singular)."""
        U = self.U
        Z = solve(np.ascontiguousarray(U))                                 # J^-1 U, (nf, k)
        C = np.diag(scale * self.c)
        G = np.linalg.solve(np.eye(self.c.size) + C @ (U.T @ Z), C)       # (I + C U^T Z)^-1 C

        def solve_modal(b):
            x = solve(b)
            return x - Z @ (G @ (U.T @ x))
        return solve_modal


def reduced_modal_damping(structure, ratios):
    """The reduced model's modal damping: diag(2 zeta_i omega_i) on each plate's first len(ratios)
    modal coordinates (dense nf x nf)."""
    d = np.zeros(structure.nf)
    for i, b in enumerate(structure.bodies):
        omega, _ = plate_modes(structure, i, len(ratios))
        off = structure.offsets[i]
        d[off:off + omega.size] = 2.0 * np.asarray(ratios[:omega.size]) * omega
    return np.diag(d)


def modal_damping_matrix(structure, ratios):
    """Dense D_modal (free dofs or modal coordinates) for the ratios (a list, lowest mode first)."""
    if not len(ratios):
        return np.zeros((structure.nf, structure.nf))
    if structure.n_modes > 0:
        return reduced_modal_damping(structure, ratios)
    return ModalDamping(structure, ratios).dense()


def tip_scaled_modes(structure, i, count):
    """Plate i's ``count`` lowest clamped modes in its elastic coordinates, each scaled to 1 m of tip
    motion: the deflection w at the tip midpoint (L, 0) is +1 m; a mode that does not move the tip
    midpoint (below MIDPOINT_SHARE of its largest tip-edge displacement: torsion, in-plane modes) is
    scaled so that its largest tip-edge nodal displacement (w, u or v) is +1 m."""
    from ..fe.plate import bfs_value
    _, Phi = plate_modes(structure, i, count)
    if Phi.shape[1] < count:
        raise ValueError(f"plate {i} has only {Phi.shape[1]} clamped modes, {count} asked for")
    body = structure.bodies[i]
    mesh = structure.meshes[structure.layout[i].plates[-1]]                     # the outboard panel's
    edge = np.flatnonzero(np.isclose(mesh.nodes[:, 0], mesh.length))          # the free edge's nodes
    out = np.zeros_like(Phi)
    for j in range(count):
        U = body.panel_fields(Phi[:, j])[-1]
        mid = bfs_value(mesh, U.ravel(), *mesh.tip_point)
        disp = U[edge][:, [0, 4, 5]].ravel()
        big = disp[np.argmax(np.abs(disp))]
        scale = mid if abs(mid) > MIDPOINT_SHARE * abs(big) else big
        out[:, j] = Phi[:, j] / scale
    return out


def initial_modal_state(structure, amplitudes, velocities):
    """(q, q') of the elastic coordinates for ``[structure] initial_modal_amplitude`` / ``_velocity``
    ([plate][mode] tables in metres and m/s of tip motion, :func:`tip_scaled_modes`; None: zero)."""
    out = []
    for table in (amplitudes, velocities):
        x = np.zeros(structure.nf)
        for i, row in enumerate(table or ()):
            if len(row):
                lo, hi = structure.offsets[i], structure.offsets[i + 1]
                x[lo:hi] += tip_scaled_modes(structure, i, len(row)) @ np.asarray(row, dtype=float)
        out.append(x)
    return out[0], out[1]
