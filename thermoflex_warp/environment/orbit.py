"""Orbit, sun, shadow and Earth view factor (the environment one satellite sees).

Kinematic circular orbit in inertial axes whose x-y plane is the orbit plane:
``r = (R_E + alt)(cos u, sin u, 0)``, ``u = u0 + n t``, ``n = sqrt(mu / r^3)``; the sun
direction ``s = (cos beta, 0, sin beta)``, so that u = 0 is orbit noon and eclipse is
centred on u = pi.  Physics, equations and limits: ``docs/environment.md``.

Units: SI throughout (m, s, rad); only the constructor's ``*_deg`` arguments are degrees.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import AU, EARTH_RADIUS, MU_EARTH, R_SUN

__all__ = [
    "earth_view_factor", "eclipse_fraction", "Environment", "Orbit",
]


def _scalar_or_array(x):
    """Return a Python float for a 0-d result, the array otherwise."""
    x = np.asarray(x)
    return float(x) if x.ndim == 0 else x


def earth_view_factor(altitude, angle, earth_radius=EARTH_RADIUS):
    """View factor [-] from a flat face to the Earth sphere.

    altitude [m] and angle [rad] (between the face normal and nadir) broadcast together.
    With H = (R_E + alt)/R_E, L = sqrt(H^2 - 1) and q = sqrt(1 - H^2 cos^2 gamma):

    - full view, gamma <= acos(1/H):            F = cos(gamma) / H^2
    - partial, acos(1/H) < gamma < pi - acos(1/H): the formula of DESIGN.md section 2,
          F = 1/2 - asin(L/(H sin g))/pi + [cos g acos(-L cos g/sin g) - L q]/(pi H^2),
      evaluated in the algebraically identical form
          F = [atan2(q, L) + (cos g atan2(q, -L cos g) - L q) / H^2] / pi
      (acos(x) = atan2(sqrt(1-x^2), x) with 1 - x^2 = q^2/(H sin g)^2 resp. q^2/sin^2 g),
      whose only square root is q; it has no division by sin g (gamma = pi is fine) and
      no asin/acos near +-1, so the O(sqrt) round-off of asin(1 - eps) is absent and the
      value is continuous to round-off at both regime limits.
    - beyond, gamma >= pi - acos(1/H):          F = 0
    """
    alt = np.asarray(altitude, dtype=float)
    g = np.asarray(angle, dtype=float)
    H = (earth_radius + alt) / earth_radius
    c = np.cos(g)
    Hc = H * c
    L = np.sqrt(np.clip(H * H - 1.0, 0.0, None))
    q = np.sqrt(np.clip((1.0 - Hc) * (1.0 + Hc), 0.0, 1.0))
    partial = (np.arctan2(q, L) + (c * np.arctan2(q, -L * c) - L * q) / (H * H)) / np.pi
    F = np.where(Hc >= 1.0, c / (H * H), np.where(Hc <= -1.0, 0.0, partial))
    return _scalar_or_array(np.clip(F, 0.0, 1.0))


def eclipse_fraction(altitude, beta, earth_radius=EARTH_RADIUS):
    """Fraction [-] of a circular orbit spent in the cylindrical shadow.

    f = (1/pi) acos( sqrt(alt^2 + 2 R_E alt) / ((R_E + alt) cos beta) ) for
    |beta| < asin(R_E / (R_E + alt)), else 0.  altitude [m], beta [rad]; vectorised.
    """
    alt = np.asarray(altitude, dtype=float)
    b = np.asarray(beta, dtype=float)
    r = earth_radius + alt
    num = np.sqrt(alt * alt + 2.0 * earth_radius * alt) / r  # = cos(beta_critical)
    cb = np.abs(np.cos(b))
    beta_crit = np.arcsin(np.clip(earth_radius / r, -1.0, 1.0))
    inside = np.abs(b) < beta_crit
    arg = np.divide(num, cb, out=np.ones(np.broadcast(num, cb).shape), where=inside & (cb > 0))
    f = np.where(inside, np.arccos(np.clip(arg, -1.0, 1.0)) / np.pi, 0.0)
    return _scalar_or_array(f)


@dataclass(frozen=True)
class Environment:
    """What the satellite sees at one instant (inertial axes, SI units)."""

    t: float  # time [s]
    u: float  # orbit angle from orbit noon [rad]
    position: np.ndarray  # (3,) system centre of mass [m]
    r_hat: np.ndarray  # (3,) unit vector, centre of Earth -> satellite [-]
    velocity: np.ndarray  # (3,) [m/s]
    sun: np.ndarray  # (3,) unit sun direction [-]
    f_sun: float  # illuminated fraction of the solar disc [0, 1]
    albedo_factor: float  # max(r_hat . sun, 0) [-]
    H: float  # (R_E + alt) / R_E [-]


class Orbit:
    """Kinematic circular orbit with a fixed sun direction.

    altitude [m]; beta_deg: sun elevation over the orbit plane [deg]; phase_deg: orbit
    angle at t = 0 from orbit noon [deg]; earth_radius [m]; shadow: "conical"
    (umbra + penumbra, Montenbruck & Gill 3.4.2) or "cylindrical" (0/1).
    """

    def __init__(self, altitude, beta_deg=0.0, phase_deg=0.0, earth_radius=EARTH_RADIUS,
                 shadow="conical"):
        if not altitude > 0.0:
            raise ValueError(f"orbit.altitude = {altitude!r} m: must be > 0")
        if not earth_radius > 0.0:
            raise ValueError(f"orbit.earth_radius = {earth_radius!r} m: must be > 0")
        if shadow not in ("conical", "cylindrical"):
            raise ValueError(f"orbit.shadow = {shadow!r}: allowed 'conical' | 'cylindrical'")
        self.altitude = float(altitude)
        self.beta_deg = float(beta_deg)
        self.phase_deg = float(phase_deg)
        self.earth_radius = float(earth_radius)
        self.shadow = shadow

    @classmethod
    def from_case(cls, case):
        """Build from ``case.orbit`` (duck-typed: altitude, beta_deg, phase_deg, earth_radius, shadow)."""
        o = case.orbit
        return cls(o.altitude, o.beta_deg, o.phase_deg, o.earth_radius, o.shadow)

    def __repr__(self):
        return (f"Orbit(altitude={self.altitude!r}, beta_deg={self.beta_deg!r}, "
                f"phase_deg={self.phase_deg!r}, earth_radius={self.earth_radius!r}, "
                f"shadow={self.shadow!r})")

    # ---- scalars -------------------------------------------------------------------
    @property
    def radius(self):
        """Orbit radius R_E + alt [m]."""
        return self.earth_radius + self.altitude

    @property
    def mean_motion(self):
        """n = sqrt(mu / r^3) [rad/s]."""
        return float(np.sqrt(MU_EARTH / self.radius ** 3))

    @property
    def period(self):
        """2 pi / n [s]."""
        return 2.0 * np.pi / self.mean_motion

    @property
    def beta(self):
        """Sun elevation over the orbit plane [rad]."""
        return float(np.radians(self.beta_deg))

    @property
    def u0(self):
        """Orbit angle at t = 0 from orbit noon [rad]."""
        return float(np.radians(self.phase_deg))

    @property
    def H(self):
        """(R_E + alt) / R_E [-]."""
        return self.radius / self.earth_radius

    @property
    def beta_critical(self):
        """|beta| at and above which the orbit never enters the cylindrical shadow [rad]."""
        return float(np.arcsin(self.earth_radius / self.radius))

    # ---- kinematics ----------------------------------------------------------------
    def angle(self, t):
        """u = u0 + n t [rad]; t [s], scalar or array."""
        return _scalar_or_array(self.u0 + self.mean_motion * np.asarray(t, dtype=float))

    def position(self, t):
        """r (cos u, sin u, 0) [m]: shape (3,) for scalar t, (N, 3) for an array."""
        u = np.asarray(self.angle(t))
        return self.radius * np.stack([np.cos(u), np.sin(u), np.zeros_like(u)], axis=-1)

    def velocity(self, t):
        """n r (-sin u, cos u, 0) [m/s]: shape (3,) or (N, 3)."""
        u = np.asarray(self.angle(t))
        v = self.mean_motion * self.radius
        return v * np.stack([-np.sin(u), np.cos(u), np.zeros_like(u)], axis=-1)

    def sun_direction(self):
        """Unit sun direction s = (cos beta, 0, sin beta) [-]."""
        b = self.beta
        return np.array([np.cos(b), 0.0, np.sin(b)])

    # ---- illumination ----------------------------------------------------------------
    def _cylindrical(self, r):
        s = self.sun_direction()
        rs = r @ s
        perp = r - rs[..., None] * s
        dark = (rs < 0.0) & (np.linalg.norm(perp, axis=-1) < self.earth_radius)
        return np.where(dark, 0.0, 1.0)

    def _disc_geometry(self, r):
        """Apparent radii a (sun), b (Earth) and separation c [rad] seen from r (..., 3)."""
        d = AU * self.sun_direction() - r  # satellite -> sun
        dn = np.linalg.norm(d, axis=-1)
        rn = np.linalg.norm(r, axis=-1)
        a = np.arcsin(np.clip(R_SUN / dn, 0.0, 1.0))
        b = np.arcsin(np.clip(self.earth_radius / rn, 0.0, 1.0))
        # angle between the directions to the Earth's centre (-r) and to the sun (d)
        c = np.arctan2(np.linalg.norm(np.cross(-r, d), axis=-1), np.sum(-r * d, axis=-1))
        return a, b, c

    def _conical(self, r):
        """Montenbruck & Gill (2000) sec. 3.4.2: the sun's disc of apparent radius a
        partly hidden by the Earth's disc of apparent radius b at separation c."""
        a, b, c = self._disc_geometry(r)
        f = np.ones_like(c)
        part = (c < a + b) & (c > np.abs(a - b))
        if np.any(part):
            ap, bp, cp = a[part], b[part], c[part]
            x = (cp * cp + ap * ap - bp * bp) / (2.0 * cp)  # chord foot from the sun's centre
            y = np.sqrt(np.clip((ap - x) * (ap + x), 0.0, None))  # half chord
            # a^2 acos(x/a) + b^2 acos((c-x)/b) - c y, with acos written as atan2
            area = ap * ap * np.arctan2(y, x) + bp * bp * np.arctan2(y, cp - x) - cp * y
            f[part] = 1.0 - area / (np.pi * ap * ap)
        f = np.where(c <= b - a, 0.0, f)  # umbra
        annular = c <= a - b  # Earth disc wholly inside the sun's (not reached in orbit)
        f = np.where(annular, 1.0 - (b * b) / (a * a), f)
        return np.clip(f, 0.0, 1.0)

    def illumination(self, t):
        """Illuminated fraction f_sun [0, 1] of the solar disc at t [s] (vectorised)."""
        r = self.position(t)
        f = self._cylindrical(r) if self.shadow == "cylindrical" else self._conical(r)
        return _scalar_or_array(f)

    def albedo_factor(self, t):
        """max(r_hat . s, 0) [-], the cosine of the sub-satellite solar zenith angle."""
        u = np.asarray(self.angle(t))
        return _scalar_or_array(np.maximum(np.cos(u) * np.cos(self.beta), 0.0))

    def environment(self, t) -> Environment:
        """Everything the heating needs at one instant t [s]."""
        t = float(t)
        r = self.position(t)
        return Environment(
            t=t, u=float(self.angle(t)), position=r, r_hat=r / np.linalg.norm(r),
            velocity=self.velocity(t), sun=self.sun_direction(),
            f_sun=float(self.illumination(t)), albedo_factor=float(self.albedo_factor(t)),
            H=float(self.H))

    # ---- shadow boundaries -------------------------------------------------------------
    def _times_of_angles(self, angles, t0, t1):
        """All t in the open interval (t0, t1) with u(t) = angle (mod 2 pi), sorted."""
        n, out = self.mean_motion, []
        for ang in angles:
            k0 = np.floor((self.u0 + n * t0 - ang) / (2.0 * np.pi))
            k1 = np.ceil((self.u0 + n * t1 - ang) / (2.0 * np.pi))
            for k in np.arange(k0, k1 + 1.0):
                t = (ang + 2.0 * np.pi * k - self.u0) / n
                if t0 < t < t1:
                    out.append(t)
        return np.array(sorted(out), dtype=float)

    def shadow_crossings(self, t0, t1) -> np.ndarray:
        """Sorted times [s] in (t0, t1) where the cylindrical shadow is entered or left.

        |cos(u - pi)| cos(beta) = sqrt(1 - (R_E/r)^2) gives u = pi -/+ acos(sqrt(1 -
        (R_E/r)^2) / cos beta); none when |beta| >= asin(R_E/r) (grazing or no shadow).
        """
        if abs(self.beta) >= self.beta_critical:
            return np.array([], dtype=float)
        rho = self.earth_radius / self.radius
        half = np.arccos(np.clip(np.sqrt(1.0 - rho * rho) / np.cos(self.beta), -1.0, 1.0))
        if half == 0.0:
            return np.array([], dtype=float)
        return self._times_of_angles([np.pi - half, np.pi + half], t0, t1)

    def penumbra_times(self, t0, t1, samples_per_half=64) -> np.ndarray:
        """Sorted times [s] in (t0, t1) where the conical shadow changes regime.

        Roots of c - (a + b) (penumbra boundary) and c - (b - a) (umbra boundary), found by
        brentq: the interval is cut where u = 0 or pi (mod 2 pi), near which c is extremal
        (it is monotone in between up to the sun's parallax, |r|/AU < 1e-3), and each piece
        is scanned at ``samples_per_half`` points for sign changes.
        """
        from scipy.optimize import brentq

        cuts = np.concatenate([[t0], self._times_of_angles([0.0, np.pi], t0, t1), [t1]])
        grid = np.unique(np.concatenate(
            [np.linspace(lo, hi, samples_per_half + 1) for lo, hi in zip(cuts[:-1], cuts[1:])]))

        def g_pen(t):
            a, b, c = self._disc_geometry(self.position(t))
            return c - (a + b)

        def g_umb(t):
            a, b, c = self._disc_geometry(self.position(t))
            return c - (b - a)

        roots = []
        for g in (g_pen, g_umb):
            vals = g(grid)
            for i in np.nonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)[0]:
                tr = brentq(lambda t: float(g(t)), grid[i], grid[i + 1], xtol=1e-9)
                if t0 < tr < t1:
                    roots.append(tr)
        return np.array(sorted(roots), dtype=float)

    # ---- attitudes -------------------------------------------------------------------
    def nadir_attitude(self, t) -> np.ndarray:
        """Hub-to-inertial rotation (columns = hub axes in inertial axes) of nadir pointing:
        +z to nadir (-r_hat), +x along the velocity, +y = z x x (= -orbit normal).
        Shape (3, 3) for scalar t, (N, 3, 3) for an array."""
        u = np.asarray(self.angle(t))
        cu, su, zero = np.cos(u), np.sin(u), np.zeros_like(u)
        x = np.stack([-su, cu, zero], axis=-1)
        z = np.stack([-cu, -su, zero], axis=-1)
        y = np.cross(z, x)
        return np.stack([x, y, z], axis=-1)

    def sun_attitude(self) -> np.ndarray:
        """Hub-to-inertial rotation of sun pointing: +z to the sun, +x = (0, 1, 0) (in the
        orbit plane, perpendicular to the sun for every beta), +y = z x x."""
        z = self.sun_direction()
        x = np.array([0.0, 1.0, 0.0])
        return np.stack([x, np.cross(z, x), z], axis=-1)

    def orbital_rate_body(self) -> np.ndarray:
        """Angular velocity of the nadir frame in hub axes [rad/s]: (0, -n, 0)."""
        return np.array([0.0, -self.mean_motion, 0.0])
