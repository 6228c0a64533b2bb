"""Generalised-alpha time integration with Newton iterations.

First-order form (Jansen, Whiting & Hulbert 2000) for ``C dT/dt + F(T, t) = 0``:

    alpha_m = (3 - rho_inf) / (2 (1 + rho_inf)),  alpha_f = 1 / (1 + rho_inf),
    gamma = 1/2 + alpha_m - alpha_f,
    T_{n+1}      = T_n + dt ((1 - gamma) V_n + gamma V_{n+1})
    V_{n+alpha_m} = V_n + alpha_m (V_{n+1} - V_n),  T_{n+alpha_f} = T_n + alpha_f (T_{n+1} - T_n)
    C V_{n+alpha_m} + F(T_{n+alpha_f}, t_n + alpha_f dt) = 0

Unknown V_{n+1} (= dT/dt at t_{n+1}); Newton matrix ``alpha_m C + alpha_f gamma dt dF/dT``.
Second order accurate, unconditionally stable for linear problems, high-frequency
spectral radius rho_inf.  The loads and heating act at t_n + dt / (1 + rho_inf).
"""
from dataclasses import dataclass

import numpy as np

from ..errors import ConvergenceError
from ..fe import linalg
from ..timing import timed


#: a kept Newton factor is refreshed when an iteration shrinks the correction by less than this
MODIFIED_NEWTON_RATE = 0.1


def same_step(h_kept, h) -> bool:
    """A kept factor serves steps of the same size: equal to 1e-9 relative (the step grid's sizes
    differ from one step to the next in their last bits)."""
    return h_kept is not None and abs(h_kept - h) <= 1e-9 * abs(h)


@dataclass(frozen=True)
class FirstOrderAlpha:
    rho_inf: float = 0.6

    @property
    def alpha_m(self) -> float:
        return (3.0 - self.rho_inf) / (2.0 * (1.0 + self.rho_inf))

    @property
    def alpha_f(self) -> float:
        return 1.0 / (1.0 + self.rho_inf)

    @property
    def gamma(self) -> float:
        return 0.5 + self.alpha_m - self.alpha_f

    def initial_rate(self, C, F0, iterative=False) -> np.ndarray:
        """Consistent initial rate: C V_0 = -F(T_0, t_0).  ``iterative`` (``linear_solver =
        "krylov"``): by Jacobi-PCG to 1e-13 in the preconditioned norm (linalg.jacobi_pcg;
        SuperLU if it does not converge), not by SuperLU (24 s of the 580x290 setup on an H200 host)."""
        if iterative:
            V, ok = linalg.jacobi_pcg(C, -F0)
            if ok:
                return V
        return linalg.solve(C, -F0)

    def step(self, T, V, t, dt, C, residual, scale, tol=1e-8, max_iter=30, step_index=None, cache=None,
             V_guess=None):
        """One step with host (SuperLU) linear solves.  ``residual(T_af, t_af) -> (F, dF/dT)``.  ``scale``
        turns dof changes into kelvin.  Newton starts from ``V_guess`` (e.g. the previous staggered
        pass's V_{n+1} of the same step), else from V_n (constant rate); the converged step is the same
        to the tolerance.

        Converged when max|scale * dT_{n+1}| <= tol * max(max|scale*T|, 1 K).  Returns
        (T_{n+1}, V_{n+1}, iterations).

        ``cache`` (a dict kept by the caller) turns on modified Newton: the factor of the Newton
        matrix is kept across iterations and steps of the same dt (:func:`same_step`) and refreshed
        when an iteration contracts the correction by less than ``MODIFIED_NEWTON_RATE``; a step
        that fails with a kept factor is retried once with a fresh one, as plain Newton would run.  The residual is
        always exact, so the converged step is the same to the tolerance; only the rate changes, and
        it stays fast because the radiation tangent is a small part of the matrix (4 eps sigma T^3
        ~ 5 W/(m^2 K) against alpha_m rho c h / (alpha_f gamma dt) ~ 1e5 W/(m^2 K) at dt = 0.05 s).
        """
        kept = None
        if cache is not None and cache.get("lu") is not None and same_step(cache.get("dt"), dt):
            kept = cache["lu"]
        if kept is not None:
            try:
                return newton(self, HostLinear(C, residual, scale, cache, kept), T, V, t, dt, tol, max_iter,
                              step_index, V_guess)
            except ConvergenceError:
                cache.pop("lu", None)          # as plain Newton would start: retry with a fresh factor
        return newton(self, HostLinear(C, residual, scale, cache, None), T, V, t, dt, tol, max_iter, step_index,
                      V_guess)


def newton(scheme, linear, T, V, t, dt, tol, max_iter, step_index, V_guess=None):
    """The Newton iteration of one first-order generalised-alpha step, for any linear backend.

    ``linear`` holds the iterate and does the work of one iteration (host arrays and SuperLU:
    :class:`HostLinear`; device arrays and Warp's CG: ``thermal_krylov.KrylovLinear``):
    ``start(scheme, T, V, t, dt, V_guess) -> ref`` (max|scale*T_n| floored at 1 K), ``iterate() ->
    change`` (one correction of V_{n+1}; its size max|scale * gamma dt dV| in kelvin),
    ``after(change, last)`` (between iterations) and ``result() -> (T_{n+1}, V_{n+1})``.
    Converged when change <= tol * ref."""
    ref = linear.start(scheme, T, V, t, dt, V_guess, step_index)
    last = np.inf
    for it in range(1, max_iter + 1):
        change = linear.iterate()
        if change <= tol * ref:
            T1, V1 = linear.result()
            return T1, V1, it
        linear.after(change, last)
        last = change
    raise ConvergenceError(
        f"Newton did not converge at t = {t + dt:.6g} s (step {step_index}): last temperature "
        f"correction {last:.3e} K after {max_iter} iterations (tolerance {tol * ref:.3e} K); "
        "reduce solver.dt (or solver.thermal_dt) or raise solver.max_iterations",
        t=t + dt, step=step_index, quantity="temperature correction")


def non_finite_residual(t_af, step_index):
    return ConvergenceError(f"thermal residual is not finite at t = {t_af:.6g} s (step {step_index})",
                            t=t_af, step=step_index, quantity="thermal residual")


class HostLinear:
    """Host arrays and SuperLU factors for :func:`newton`; ``cache`` (a dict, or None for plain
    Newton) keeps the factor across iterations and steps (modified Newton, see FirstOrderAlpha.step)."""

    def __init__(self, C, residual, scale, cache=None, lu=None):
        self.C, self.residual, self.scale, self.cache, self.lu = C, residual, scale, cache, lu

    def start(self, scheme, T, V, t, dt, V_guess, step_index):
        self.am, self.af, self.g = scheme.alpha_m, scheme.alpha_f, scheme.gamma
        self.T, self.V, self.dt, self.step_index = T, V, dt, step_index
        self.t_af = t + self.af * dt
        self.V1 = np.array(V if V_guess is None else V_guess, dtype=float)
        return max(float(np.max(np.abs(self.scale * T))), 1.0)

    def iterate(self):
        am, af, g, dt, T, V = self.am, self.af, self.g, self.dt, self.T, self.V
        T1 = T + dt * ((1.0 - g) * V + g * self.V1)
        T_af = T + af * (T1 - T)
        F, J = self.residual(T_af, self.t_af)
        R = self.C @ (V + am * (self.V1 - V)) + F
        if not np.all(np.isfinite(R)):
            raise non_finite_residual(self.t_af, self.step_index)
        with timed("solve"):
            self.fresh = self.lu is None
            if self.fresh:
                self.lu = linalg.factorize((am * self.C + (af * g * dt) * J).tocsc(), check=False)
                if self.cache is not None:
                    self.cache.update(dt=dt, lu=self.lu, factorizations=self.cache.get("factorizations", 0) + 1)
            dV = self.lu.solve(-R)
        self.V1 = self.V1 + dV
        return float(np.max(np.abs(self.scale * (g * dt) * dV)))

    def after(self, change, last):
        if self.cache is None or (not self.fresh and not change <= MODIFIED_NEWTON_RATE * last):
            self.lu = None                     # plain Newton, or a kept factor that no longer contracts

    def result(self):
        T1 = self.T + self.dt * ((1.0 - self.g) * self.V + self.g * self.V1)
        return T1, self.V1
