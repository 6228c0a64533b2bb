"""Solar-array drives: the wing frame turning relative to the hub about the drive axis (docs/wings.md).

A wing's panels sit, in hub axes, at u = r + C(t) (x0 + N q) with r the wing root (on the drive
axis s) and C(t) = R_s(psi(t)) C_ref, C_ref the panels' axes at the case's ``drive_angle_deg`` and
psi = phi - phi0 the drive's turn since.  A drive is rheonomic here: phi(t) is a function of time
(``fixed``: constant; ``prescribed``: phi0 + the rate ``drive_rate`` reached over ``drive_spin_up``
seconds by a smooth (1 - cos) start), so the hub, the wing and the drive's torque follow from the
equations of motion with the wing's relative angular velocity Omega = phi' s and acceleration
Omega' = phi'' s (structure/system.py).  The torque the drive applies to the wing is the root
moment's component on the drive axis.
"""
import math

import numpy as np

from ..rotations import rotvec_to_matrix


class Drive:
    """phi(t) [rad], phi'(t) [rad/s], phi''(t) [rad/s^2] of one wing's drive and its rotation R_s(psi)."""

    def __init__(self, section):
        self.kind = section.drive
        self.axis = np.asarray(section.span_axis, dtype=float)
        self.axis = self.axis / np.linalg.norm(self.axis)
        self.phi0 = math.radians(section.drive_angle_deg)
        self.rate = float(section.drive_rate) if self.kind == "prescribed" else 0.0
        self.spin_up = float(section.drive_spin_up)
        self.profile = None
        times = getattr(section, "drive_times", None)
        if self.kind == "prescribed" and times is not None:
            from scipy.interpolate import CubicSpline
            #: phi(t): the C2 spline through the table, at rest at both ends (held after the last time)
            self.profile = CubicSpline(np.asarray(times, dtype=float), np.radians(section.drive_angles_deg),
                                       bc_type="clamped")
            self.t_last = float(times[-1])
            self.phi0 = math.radians(section.drive_angles_deg[0])

    @property
    def moving(self) -> bool:
        return self.rate != 0.0 or self.profile is not None

    def kinematics(self, t):
        """(phi, phi', phi'') at time t [s]."""
        t = float(t)
        if self.profile is not None:       # the angle table (phi0 = its first angle)
            tc = min(max(t, 0.0), self.t_last)
            phi = float(self.profile(tc))
            if t != tc:
                return phi, 0.0, 0.0
            return phi, float(self.profile(tc, 1)), float(self.profile(tc, 2))
        T, w = self.spin_up, self.rate
        if w == 0.0:
            return self.phi0, 0.0, 0.0
        if T <= 0.0 or t >= T:
            lag = 0.5 * w * T if T > 0.0 else 0.0          # the angle the smooth start lags behind
            return self.phi0 + w * t - lag, w, 0.0
        if t <= 0.0:
            return self.phi0, 0.0, 0.0
        x = math.pi * t / T
        phi = self.phi0 + 0.5 * w * (t - T / math.pi * math.sin(x))
        return phi, 0.5 * w * (1.0 - math.cos(x)), 0.5 * w * math.pi / T * math.sin(x)

    def rotation(self, t):
        """R_s(phi(t) - phi0): hub axes, the wing's turn since the case's drive angle."""
        return rotvec_to_matrix((self.kinematics(t)[0] - self.phi0) * self.axis)


class SunTrackingDrive(Drive):
    """A sun-tracking drive: a stiff servo whose angle follows the PD law on a reference phi_r,

        J phi'' = kp (phi_r - phi) + kd (phi_r' - phi'),

    J = drive_inertia + the wing's inertia about the drive axis.  The reference follows the target
    phi_t, the angle that points the cells' normal at the sun's projection on the plane normal to the
    axis (for the computed hub attitude at each step's start; phi_t' its rate there), no faster than
    ``rate_limit``: over each step it is a ramp toward where the target will be at the step's end, its
    rate clipped to +-rate_limit.  The law is then solved exactly over the step (e = phi_r - phi is
    the damped oscillator J e'' + kd e' + kp e = 0).  At t = 0 the reference is the target.  The
    wing's own reaction does not slow the servo (a stiff, geared drive): the torque it takes is the
    drive_torque output."""

    def __init__(self, section):
        super().__init__(section)
        self.kp, self.kd = float(section.kp), float(section.kd)
        self.rate_limit = float(section.rate_limit)
        self.drive_inertia = float(section.drive_inertia)
        self.J = None                       # set by the structure (the wing's axial inertia added)
        self.segment = None                 # (t_n, h, phi_n, phid_n, phir_n, reference rate)
        self.C_ref = None
        #: +1: the cells are on the panels' top face (+z), -1: on the bottom (the inboard panel's cell_face)
        self.cell_sign = 1.0
        #: t -> (phi_t, phi_t'): the ideal pointing of a rigid satellite's wing (thermal-only runs)
        self.ideal = None

    @property
    def moving(self) -> bool:
        return True

    def aim(self, C_ref, cell_face):
        """The cells the servo points: the inboard panel's axes at phi0 and its ``cell_face``."""
        self.C_ref = np.asarray(C_ref, dtype=float)
        self.cell_sign = 1.0 if cell_face == "top" else -1.0

    def begin_step(self, t, h, phi, phid, phir, target, target_rate):
        """Plan the drive's motion over [t, t + h] from its state (phi, phi', phi_r) and the target."""
        aim = phir + _wrap(target + target_rate * h - phir)
        rate = float(np.clip((aim - phir) / h, -self.rate_limit, self.rate_limit))
        self.segment = (float(t), float(h), float(phi), float(phid), float(phir), rate)

    def _pd(self, tau, e0, ed0):
        """(e, e', e'') at tau of J e'' + kd e' + kp e = 0 from (e0, e0'): exp(M tau) of M = [[0, 1],
        [-a, -b]] (a = kp / J, b = kd / J) in closed form, exp(M tau) = e^(sigma tau) (c I + s (M - sigma I))
        with sigma = -b / 2 and (M - sigma I)^2 = D I, D = b^2 / 4 - a (c, s: cosh and sinh / sqrt(D),
        cos and sin / sqrt(-D), or 1 and tau)."""
        J = self.J
        a, b = self.kp / J, self.kd / J
        sigma, D = -0.5 * b, 0.25 * b * b - a
        x = abs(D) * tau * tau
        if x < 1e-8:                                           # the series, to O(D^2 tau^5)
            c, sn = 1.0 + 0.5 * D * tau * tau, tau * (1.0 + D * tau * tau / 6.0)
        elif D > 0.0:
            r = math.sqrt(D)
            c, sn = math.cosh(r * tau), math.sinh(r * tau) / r
        else:
            r = math.sqrt(-D)
            c, sn = math.cos(r * tau), math.sin(r * tau) / r
        g = math.exp(sigma * tau)
        # M - sigma I = [[-sigma, 1], [-a, -b - sigma]]
        e = g * (c * e0 + sn * (-sigma * e0 + ed0))
        ed = g * (c * ed0 + sn * (-a * e0 + (-b - sigma) * ed0))
        return e, ed, -(self.kp * e + self.kd * ed) / J                     # e, e', e'' (= -phi'')

    def kinematics(self, t):
        if self.segment is None:
            if self.ideal is not None:
                phi, rate = self.ideal(t)
                return phi, rate, 0.0
            return self.phi0, 0.0, 0.0
        t0, h, phi, phid, phir, rate = self.segment
        tau = max(float(t) - t0, 0.0)           # past the step: the same law, carried on (consistent)
        e, ed, edd = self._pd(tau, phir - phi, rate - phid)
        return phir + rate * tau - e, rate - ed, -edd

    def reference(self, t):
        """phi_r(t) [rad] over the planned step."""
        t0, h, _, _, phir, rate = self.segment
        return phir + rate * max(float(t) - t0, 0.0)


def _wrap(x):
    """x [rad] wrapped to (-pi, pi]."""
    return math.pi - (math.pi - x) % (2.0 * math.pi)


def sun_target(drive, C_ref, A, w, sun):
    """(phi_t, phi_t') [rad, rad/s]: the drive angle that points the wing's reference cell normal (C_ref's
    third column, at phi0, negated for cells on the bottom face) at the sun's projection on the plane normal to the drive axis, for the hub
    attitude A and rate w (hub axes) and the inertial sun direction; phi_t' from the sun's apparent
    turn -w x s_hub (the sun's own motion, 1 deg a day, left out)."""
    s = drive.axis
    sun_h = np.asarray(A).T @ np.asarray(sun, dtype=float)
    p = sun_h - (sun_h @ s) * s
    pd = -np.cross(w, sun_h)
    pd = pd - (pd @ s) * s
    n = getattr(drive, "cell_sign", 1.0) * C_ref[:, 2]
    angle = math.atan2(float(np.cross(n, p) @ s), float(n @ p))
    pp = float(p @ p)
    rate = float(np.cross(p, pd) @ s) / pp if pp > 0.0 else 0.0
    return drive.phi0 + angle, rate


def drives_of(layout):
    """One Drive a wing (None for a [[plate]], clamped to the hub)."""
    out = []
    for lay in layout:
        if lay.section is None:
            out.append(None)
        elif lay.section.drive == "sun-tracking":
            out.append(SunTrackingDrive(lay.section))
        else:
            out.append(Drive(lay.section))
    return out


# ------------------------------------------------------------------ the turning frame's inertia terms
def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0


def relative_terms(b, Om, Omd, w, q, qd, B):
    """The inertia of a body's turn relative to the hub (Omega = phi' s, Omega' = phi'' s, hub axes)
    beyond the hub-frame terms: with rho = u - r (r on the drive axis) and v_e = C N q' the extra
    acceleration of each point is

        e = E rho + 2 Omega x v_e,     E = skew(Omega') + skew(Omega)^2 + 2 skew(w) skew(Omega)

    Returns (int e dm [N/kg kg: hub axes], int u x e dm [about the hub origin, hub axes], int N^T C^T e dm
    [elastic coordinates]): the body's extra translational, rotational and elastic inertia forces."""
    E = _skew(Omd) + _skew(Om) @ _skew(Om) + 2.0 * _skew(w) @ _skew(Om)
    S, J_urho = _moments(b, q, B)
    F = E @ (S - b.mass * b.root) + 2.0 * np.cross(Om, b.translation_coupling() @ qd)
    M = np.einsum("abc,cd,bd->a", _EPS, E, J_urho) + b.gyroscopic_moment(Om, qd, B)
    E_P = b.C.T @ E @ b.C
    B_rel = np.asarray(B) - np.einsum("ik,j->ijk", b.Sbar, b.rP)
    f = np.einsum("ij,ijk->k", E_P, B_rel) + b.coriolis(Om, qd)
    return F, M, f


def relative_momentum(b, Om, q, B):
    """(int Omega x rho dm [hub axes], int u x (Omega x rho) dm [hub axes]): the body's linear and
    angular momentum of its turn relative to the hub."""
    S, J_urho = _moments(b, q, B)
    return np.cross(Om, S - b.mass * b.root), np.trace(J_urho) * Om - J_urho.T @ Om


def _moments(b, q, B):
    """(S = int u dm, J_urho = int u rho^T dm) of a body [hub axes], rho = u - r from its root r."""
    S = b.first_moment(q)
    return S, b.C @ b.second_moment_P(q, B) @ b.C.T - np.outer(S, b.root)
