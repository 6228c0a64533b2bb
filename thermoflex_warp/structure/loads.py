"""External loads of a case's ``[[load]]`` entries (docs/structure.md, 'Loads').

Each load is ``amplitude * profile(t) * direction``:

- ``hub_force`` (hub axes) at the hub centre: Q_R += A F, no moment about the hub origin;
- ``hub_torque`` (hub axes): Q_w += tau;
- ``plate_force`` at the plate point p = (x, y) (plate axes, a direction fixed in plate axes, so it
  turns with the hub, not with the deformed surface): from the virtual work F_I . dr with
  r = R + A u_bar(p), u_bar = r_root + C (x0 + N(p) q),

      Q_R += A C F,   Q_w += u_bar(p) x (C F),   Q_q += N(p)^T F

  N(p) the 3 x nf interpolation at p: the BFS basis for w (the consistent nodal load of a point
  force: a force on the value dofs and moments on the slope dofs) and the bilinear one for u, v
  (projected on the modes for the reduced model).

With a prescribed hub only Q_q acts (the profile imposes the hub's motion).  Loads act at the
scheme's load instant t_f (solvers/structural.py); their change with q (u_bar's moment arm)
is left out of the modified-Newton tangent.
"""
import numpy as np

from ..fe.plate import hermite_np


def profile(load, t):
    """The time profile [-] of a LoadSection at time t [s]."""
    kind = load.profile
    if kind == "step":
        return 1.0 if t >= load.t0 else 0.0
    if kind == "pulse":
        return 1.0 if load.t0 <= t < load.t0 + load.duration else 0.0
    if kind == "ramp":
        return float(np.clip((t - load.t0) / load.duration, 0.0, 1.0))
    return float(np.interp(t, load.times, load.values))


def point_interpolation(mesh, body, x, y, panel=0):
    """N(p): (3, nf) rows giving (u, v, w) [m] at plate point (x, y) of the body's panel ``panel`` (its
    mesh ``mesh``) from the body's elastic coordinates."""
    e, s, t = mesh.locate(x, y)
    N = np.zeros((3, 6 * mesh.n_nodes))
    corners = [(0, 0), (1, 0), (1, 1), (0, 1)]
    bil = mesh.bilinear_weights(s, t)
    for k, node in enumerate(mesh.connectivity[e]):
        ix, iy = corners[k]
        for d in range(4):
            N[2, 6 * node + d] = hermite_np(s, mesh.a, ix, d % 2) * hermite_np(t, mesh.b, iy, d // 2)
        N[0, 6 * node + 4] = bil[k]
        N[1, 6 * node + 5] = bil[k]
    return body.panel_project(panel, N)


class CaseLoads:
    """The case's loads on a Structure: ``at(t, A, q) -> (Q_R [N, inertial], Q_w [N m, hub], Q_q [N])``."""

    def __init__(self, structure, loads):
        self.st = structure
        self.loads = tuple(loads)
        self.points = {}
        for k, ld in enumerate(self.loads):
            if ld.type == "plate_force":
                w, panel = structure.panel_of[ld.plate]
                b, mesh = structure.bodies[w], structure.meshes[ld.plate]
                self.points[k] = (point_interpolation(mesh, b, *ld.point, panel=panel), np.array([*ld.point, 0.0]))

    def _plate_force(self, k, F, q):
        """(plate i, its body's dof slice, N(p), the force C F [N, hub axes], its point u_bar(p) [m, hub
        axes]) of the plate_force load k with plate-axes force F at elastic coordinates q."""
        i = self.loads[k].plate
        w, _ = self.st.panel_of[i]
        b = self.st.bodies[w]
        N, x0 = self.points[k]
        sl = slice(self.st.offsets[w], self.st.offsets[w + 1])
        return i, sl, N, b.C @ F, self.st.meshes[i].root + b.C @ (x0 + N @ q[sl])

    def at(self, t, A, q):
        st = self.st
        QR, Qw, Qq = np.zeros(3), np.zeros(3), np.zeros(st.nf)
        for k, ld in enumerate(self.loads):
            p = profile(ld, t)
            if p == 0.0:
                continue
            F = ld.amplitude * p * np.asarray(ld.direction)
            if ld.type == "hub_force":
                QR += A @ F
            elif ld.type == "hub_torque":
                Qw += F
            else:
                _, sl, N, CF, u_bar = self._plate_force(k, F, q)
                Qq[sl] += N.T @ F
                QR += A @ CF
                Qw += np.cross(u_bar, CF)
        return QR, Qw, Qq

    def on_plates(self, t, q):
        """Per plate (force [N], moment about the hub origin [N m]), hub axes, of the plate_force loads
        at time t (the root loads' external part, Structure.root_loads)."""
        out = [(np.zeros(3), np.zeros(3)) for _ in self.st.meshes]
        for k, ld in enumerate(self.loads):
            p = profile(ld, t)
            if ld.type != "plate_force" or p == 0.0:
                continue
            i, _, _, CF, u_bar = self._plate_force(k, ld.amplitude * p * np.asarray(ld.direction), q)
            F, M = out[i]
            out[i] = (F + CF, M + np.cross(u_bar, CF))
        return out
