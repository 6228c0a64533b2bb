"""First-order generalised-alpha time stepping with Newton iterations
(thermoflex_warp.solvers.integrator.FirstOrderAlpha; DESIGN.md section 2, "Time stepping").

Reference: Jansen, Whiting & Hulbert, Comput. Methods Appl. Mech. Engrg. 190 (2000)
305-319, for C dT/dt + F(T, t) = 0:
    alpha_m = (3 - rho_inf) / (2 (1 + rho_inf)),  alpha_f = 1 / (1 + rho_inf),
    gamma = 1/2 + alpha_m - alpha_f,
second-order accurate, unconditionally stable for linear problems, with spectral radius
rho_inf as lambda dt -> infinity.  Test problems are small, with scipy.sparse CSR C and
Jacobians; residual(T, t) -> (F, dF/dT).
"""
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.linalg import expm

from thermoflex_warp.errors import ConvergenceError
from thermoflex_warp.solvers.integrator import FirstOrderAlpha

RHOS = [0.0, 0.5, 0.6, 1.0]
from thermoflex_warp.constants import SIGMA  # noqa: E402


def _run(alpha, C, residual, T0, t_end, n, tol=1e-13, max_iter=30, scale=1.0):
    """n steps of size t_end / n from the consistent initial rate; returns (T, V, max iterations)."""
    dt = t_end / n
    T = np.array(T0, dtype=float)
    V = np.atleast_1d(alpha.initial_rate(C, residual(T, 0.0)[0]))
    its = 0
    for k in range(n):
        T, V, it = alpha.step(T, V, k * dt, dt, C, residual, scale, tol=tol, max_iter=max_iter,
                              step_index=k)
        its = max(its, it)
    return T, V, its


def _fitted_order(dts, errs):
    return float(np.polyfit(np.log(dts), np.log(errs), 1)[0])


# --------------------------------------------------------------------------------------
# coefficients
# --------------------------------------------------------------------------------------
# hand values of the JWH 2000 formulas (exact fractions)
HAND = {0.0: (3 / 2, 1.0, 1.0), 0.5: (5 / 6, 2 / 3, 2 / 3), 0.6: (3 / 4, 5 / 8, 5 / 8), 1.0: (1 / 2, 1 / 2, 1 / 2)}


@pytest.mark.parametrize("rho", RHOS)
def test_coefficients_jansen_whiting_hulbert(rho):
    """alpha_m, alpha_f, gamma against the JWH 2000 formulas and their hand-evaluated
    fractions (rho = 1: the trapezoidal/midpoint rule 1/2, 1/2, 1/2; rho = 0: 3/2, 1, 1);
    the conditions of second order (gamma = 1/2 + alpha_m - alpha_f) and of unconditional
    stability (alpha_m >= alpha_f >= 1/2).  Exact to round-off (1e-15).  The default is
    rho_inf = 0.6 (DESIGN.md)."""
    a = FirstOrderAlpha(rho)
    am, af, g = (3 - rho) / (2 * (1 + rho)), 1 / (1 + rho), 0.5 + (3 - rho) / (2 * (1 + rho)) - 1 / (1 + rho)
    assert (a.alpha_m, a.alpha_f, a.gamma) == pytest.approx((am, af, g), rel=1e-15)
    assert (a.alpha_m, a.alpha_f, a.gamma) == pytest.approx(HAND[rho], rel=1e-15)
    assert a.gamma == pytest.approx(0.5 + a.alpha_m - a.alpha_f, rel=1e-15)
    assert a.alpha_m >= a.alpha_f >= 0.5
    assert FirstOrderAlpha().rho_inf == 0.6


@pytest.mark.parametrize("rho", [0.0, 0.6, 1.0])
def test_residual_evaluated_at_t_alpha_f_and_initial_rate(rho):
    """The balance (and so the loads and heating) is evaluated at t_n + alpha_f dt =
    t_n + dt / (1 + rho_inf) and at T_{n+alpha_f} = T_n + alpha_f (T_{n+1} - T_n);
    initial_rate solves C V0 = -F(T0, t0).  Exact up to round-off."""
    a = FirstOrderAlpha(rho)
    C = sp.csr_matrix(np.array([[2.0, 0.5], [0.5, 1.0]]))
    K = np.array([[3.0, -1.0], [-1.0, 2.0]])
    calls = []

    def residual(T, t):
        calls.append((t, T.copy()))
        return K @ T - np.array([1.0, t]), sp.csr_matrix(K)

    T0 = np.array([1.0, -2.0])
    V0 = a.initial_rate(C, residual(T0, 0.0)[0])
    assert np.allclose(C @ V0, -(K @ T0 - [1.0, 0.0]), rtol=0, atol=1e-14)
    calls.clear()
    t, dt = 3.0, 0.25
    T1, V1, it = a.step(T0, V0, t, dt, C, residual, 1.0, tol=1e-13, step_index=0)
    assert all(tc == pytest.approx(t + dt / (1 + rho), rel=1e-15) for tc, _ in calls)
    assert np.allclose(calls[-1][1], T0 + a.alpha_f * (T1 - T0), rtol=0, atol=1e-12)
    # the update relations hold for the returned pair
    assert np.allclose(T1, T0 + dt * ((1 - a.gamma) * V0 + a.gamma * V1), rtol=0, atol=1e-14)
    Vam = V0 + a.alpha_m * (V1 - V0)
    Taf = T0 + a.alpha_f * (T1 - T0)
    assert np.allclose(C @ Vam + K @ Taf - [1.0, t + a.alpha_f * dt], 0.0, atol=1e-12)


# --------------------------------------------------------------------------------------
# accuracy
# --------------------------------------------------------------------------------------
def _scalar_problem():
    """c y' + k y = f0 sin(w t), y(0) = y0: y = y_p + (y0 - y_p(0)) exp(-k t / c),
    y_p = f0 (k sin wt - c w cos wt) / (k^2 + c^2 w^2)."""
    c, k, f0, w, y0 = 2.0, 3.0, 4.0, 1.0, 1.0

    def exact(t):
        yp = lambda s: f0 * (k * np.sin(w * s) - c * w * np.cos(w * s)) / (k * k + c * c * w * w)
        return yp(t) + (y0 - yp(0.0)) * np.exp(-k * t / c)

    J = sp.csr_matrix([[k]])

    def residual(T, t):
        return k * T - f0 * np.sin(w * t), J

    return sp.csr_matrix([[c]]), residual, np.array([y0]), exact


def _system_problem():
    """C y' + K y = f_s sin(w t) + f_c cos(w t), C, K symmetric positive definite: y_p =
    a sin wt + b cos wt with K a - w C b = f_s, w C a + K b = f_c, and
    y = y_p + expm(-C^-1 K t) (y0 - b)."""
    Cd = np.array([[2.0, 0.5], [0.5, 1.0]])
    K = np.array([[3.0, -1.0], [-1.0, 2.0]])
    fs, fc, w = np.array([1.0, -0.5]), np.array([0.3, 2.0]), 1.7
    y0 = np.array([1.0, -1.0])
    ab = np.linalg.solve(np.block([[K, -w * Cd], [w * Cd, K]]), np.concatenate([fs, fc]))
    a, b = ab[:2], ab[2:]
    Ainv = np.linalg.solve(Cd, K)

    def exact(t):
        return a * np.sin(w * t) + b * np.cos(w * t) + expm(-Ainv * t) @ (y0 - b)

    J = sp.csr_matrix(K)

    def residual(T, t):
        return K @ T - fs * np.sin(w * t) - fc * np.cos(w * t), J

    return sp.csr_matrix(Cd), residual, y0, exact


@pytest.mark.parametrize("problem", [_scalar_problem, _system_problem], ids=["scalar", "2x2"])
@pytest.mark.parametrize("rho", [0.0, 0.6, 1.0])
def test_linear_global_error_is_second_order(problem, rho):
    """Forced linear problems with closed forms (see the builders): the global error at
    t = 2 (about three decay times c/k), over 5 step sizes dt = 2/8 ... 2/128 (4 halvings;
    w dt <= 0.43, inside the asymptotic range), has a fitted log-log slope in [1.8, 2.3]
    (JWH 2000: second order for every rho_inf with the consistent initial rate).  Newton
    tolerance 1e-13 keeps the iteration error far below the smallest discretisation error
    (~1e-5).  The error itself is within the leading-term size dt^2 t_end max|y'''| (the
    scheme's error constant is < 1; max|y'''| from third differences of the closed form)."""
    C, residual, y0, exact = problem()
    a = FirstOrderAlpha(rho)
    ns = [8, 16, 32, 64, 128]
    errs = [np.max(np.abs(_run(a, C, residual, y0, 2.0, n)[0] - exact(2.0))) for n in ns]
    p = _fitted_order([2.0 / n for n in ns], errs)
    assert 1.8 <= p <= 2.3, (p, errs)
    ts, h = np.linspace(0.0, 2.0, 401), 5e-3
    ys = np.array([exact(t) for t in ts])
    m3 = np.max(np.abs(np.diff(ys, 3, axis=0))) / h ** 3
    assert errs[-1] <= (2.0 / ns[-1]) ** 2 * 2.0 * m3


# --------------------------------------------------------------------------------------
# stability
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("rho", RHOS)
def test_spectral_radius_at_infinity_is_rho_inf(rho):
    """y' = -lambda y, lambda dt = 1e6: one step maps the state (y_n, dt V_n) linearly to
    (y_{n+1}, dt V_{n+1}); the amplification matrix is built column by column from steps
    started at (1, 0) and (0, 1), and its spectral radius tends to rho_inf as lambda dt ->
    infinity (JWH 2000).  Its two eigenvalues coincide in that limit (1 - 1/alpha_f =
    1 - 1/gamma = -rho_inf, a double root), so an O(1/(lambda dt)) perturbation moves them
    by O((lambda dt)^-1/2) = 1e-3: tolerance 2e-3.  rho = 1 keeps the stiff mode
    undamped, rho = 0 annihilates it."""
    a = FirstOrderAlpha(rho)
    lam, dt = 1e6, 1.0
    C = sp.csr_matrix([[1.0]])
    residual = lambda T, t: (lam * T, sp.csr_matrix([[lam]]))
    cols = []
    for y0, w0 in ((1.0, 0.0), (0.0, 1.0)):
        T1, V1, _ = a.step(np.array([y0]), np.array([w0 / dt]), 0.0, dt, C, residual, 1.0, tol=1e-13)
        cols.append([T1[0], dt * V1[0]])
    G = np.array(cols).T
    ev = np.linalg.eigvals(G)
    tol = 2.0 / np.sqrt(lam * dt)
    assert np.max(np.abs(ev)) == pytest.approx(rho, abs=tol)
    # JWH's choice puts both roots at -rho_inf (1 - 1/alpha_f = 1 - 1/gamma)
    assert np.all(np.abs(ev + rho) <= tol)
    # unconditional stability: from a consistent start |y| never exceeds |y0| (20 steps)
    y, V = np.array([1.0]), np.array([-lam])
    for k in range(20):
        y, V, _ = a.step(y, V, k * dt, dt, C, residual, 1.0)
        assert abs(y[0]) <= 1.0


def test_spectral_radius_low_frequency_follows_exact_decay():
    """For lambda dt -> 0 the principal root of the amplification matrix is exp(-lambda dt)
    to O((lambda dt)^3) (second order): with lambda dt = 1e-2 the difference is below
    (lambda dt)^3 = 1e-6 for every rho_inf."""
    lam, dt = 1.0, 1e-2
    C = sp.csr_matrix([[1.0]])
    residual = lambda T, t: (lam * T, sp.csr_matrix([[lam]]))
    for rho in RHOS:
        a = FirstOrderAlpha(rho)
        cols = []
        for y0, w0 in ((1.0, 0.0), (0.0, 1.0)):
            T1, V1, _ = a.step(np.array([y0]), np.array([w0 / dt]), 0.0, dt, C, residual, 1.0, tol=1e-14)
            cols.append([T1[0], dt * V1[0]])
        ev = np.linalg.eigvals(np.array(cols).T)
        principal = ev[np.argmin(np.abs(ev - np.exp(-lam * dt)))]
        assert abs(principal - np.exp(-lam * dt)) < (lam * dt) ** 3


# --------------------------------------------------------------------------------------
# nonlinear (radiation)
# --------------------------------------------------------------------------------------
# a 2 mm aluminium sheet radiating from both faces: c = rho c_p h, e = (eps_t + eps_b) sigma
C_AREAL = 2700.0 * 896.0 * 0.002      # J/(m^2 K)
E_RAD = 1.65 * SIGMA                  # W/(m^2 K^4)
Y0 = 340.0                            # K


def _radiation_residual(T, t):
    return E_RAD * T ** 4, sp.csr_matrix(np.diag(4.0 * E_RAD * T ** 3))


def _radiation_exact(t):
    """c y' = -e y^4: y = y0 (1 + 3 e y0^3 t / c)^(-1/3) (DESIGN.md section 4, lumped cooling)."""
    return Y0 * (1.0 + 3.0 * E_RAD * Y0 ** 3 * t / C_AREAL) ** (-1.0 / 3.0)


@pytest.mark.parametrize("rho", [0.0, 0.6, 1.0])
def test_radiative_cooling_second_order_against_closed_form(rho):
    """Lumped radiative cooling over 2000 s (~4.5 time constants c / (3 e y0^3) = 440 s,
    y falls from 340 K to ~200 K): the error against the closed form has a fitted order in
    [1.8, 2.3] over dt = 250 ... 15.6 s (4 halvings), and at the smallest step is within
    the leading truncation bound dt^2 int |y'''| dt = dt^2 |y''(0)| (y'' = 4 e^2 y^7 / c^2
    decreases monotonically; the scheme's error constant is < 1, 1/12 for the trapezoidal
    rule): 0.19 K at dt = 15.6 s.  Newton tolerance 1e-11 (3e-9 K, far below the ~1e-3 K
    smallest discretisation error)."""
    a = FirstOrderAlpha(rho)
    C = sp.csr_matrix([[C_AREAL]])
    ns = [8, 16, 32, 64, 128]
    errs = [abs(_run(a, C, _radiation_residual, [Y0], 2000.0, n, tol=1e-11)[0][0] - _radiation_exact(2000.0))
            for n in ns]
    p = _fitted_order([2000.0 / n for n in ns], errs)
    assert 1.8 <= p <= 2.3, (p, errs)
    ypp0 = 4.0 * E_RAD ** 2 * Y0 ** 7 / C_AREAL ** 2
    assert errs[-1] <= (2000.0 / ns[-1]) ** 2 * ypp0


def test_radiative_newton_converges_quadratically():
    """One Newton step on c y' = -e y^4 with dt = 200 s (~ half a time constant): with the
    default tolerance 1e-8 it takes <= 6 iterations, and the successive corrections of
    T_{n+alpha_f} contract quadratically.  Newton on g(V) = c V_am + e T_af^4, with T_af
    affine in V_{n+1} (dT_af = a dV, a = alpha_f gamma dt), gives d_{k+1} <= K d_k^2,
    K = g'' / (2 g' a) = 6 e T^2 a / (c alpha_m + 4 e T^3 a) (at most 1.5 / T), taken at
    the extreme iterates; a factor 1.5 covers d_k vs the true error (e_k = d_k + e_{k+1}).
    A Jacobian off by a factor 2 would give linear contraction d_{k+1} ~ d_k / 2, about 40
    times this bound at the first pair.  Corrections below 1e-9 T are round-off dominated
    and not tested."""
    for rho in RHOS:
        a = FirstOrderAlpha(rho)
        C = sp.csr_matrix([[C_AREAL]])
        T0 = np.array([Y0])
        V0 = a.initial_rate(C, _radiation_residual(T0, 0.0)[0])
        _, _, it = a.step(T0, V0, 0.0, 200.0, C, _radiation_residual, 1.0, step_index=0)
        assert it <= 6
        seen = []

        def residual(T, t):
            seen.append(float(T[0]))
            return _radiation_residual(T, t)

        try:
            a.step(T0, V0, 0.0, 200.0, C, residual, 1.0, tol=1e-15, max_iter=8, step_index=0)
        except ConvergenceError:
            pass  # tol 1e-15 may be below round-off: the corrections are what is tested
        d = np.abs(np.diff(seen))
        Tmin, Tmax = min(seen), max(seen)
        aa = a.alpha_f * a.gamma * 200.0
        K = 6 * E_RAD * Tmax ** 2 * aa / (C_AREAL * a.alpha_m + 4 * E_RAD * Tmin ** 3 * aa)
        pairs = [(d[k], d[k + 1]) for k in range(len(d) - 1) if d[k + 1] > 1e-9 * Tmin]
        assert len(pairs) >= 2  # the test sees at least two contractions
        for dk, dk1 in pairs:
            assert dk1 <= 1.5 * K * dk * dk


# --------------------------------------------------------------------------------------
# failures
# --------------------------------------------------------------------------------------
def test_non_converging_step_raises_with_time_and_step():
    """max_iter = 1 on the nonlinear radiation problem with a tight tolerance: the first
    correction (of order the step change, kelvins) cannot meet 1e-12 * 340 K, so
    ConvergenceError is raised; it names the time t_n + dt and the step index in its message
    and attributes."""
    a = FirstOrderAlpha(0.6)
    C = sp.csr_matrix([[C_AREAL]])
    T0 = np.array([Y0])
    V0 = a.initial_rate(C, _radiation_residual(T0, 0.0)[0])
    t, dt = 1200.0, 100.0
    with pytest.raises(ConvergenceError) as ei:
        a.step(T0, V0, t, dt, C, _radiation_residual, 1.0, tol=1e-12, max_iter=1, step_index=12)
    e = ei.value
    assert isinstance(e, RuntimeError)
    assert e.t == pytest.approx(t + dt) and e.step == 12
    msg = str(e)
    assert "1300" in msg and "step 12" in msg
    assert "1 iterations" in msg


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_residual_raises(bad):
    """A residual that is not finite (e.g. T^4 overflowing, or NaN from a model) raises
    ConvergenceError at once, naming the step and a time inside the step
    (t_n + alpha_f dt, where it was evaluated)."""
    a = FirstOrderAlpha(0.6)
    C = sp.csr_matrix([[1.0, 0.0], [0.0, 1.0]])

    def residual(T, t):
        return np.array([T[0], bad]), sp.identity(2, format="csr")

    t, dt = 50.0, 2.0
    with pytest.raises(ConvergenceError) as ei:
        a.step(np.array([1.0, 1.0]), np.zeros(2), t, dt, C, residual, 1.0, step_index=3)
    e = ei.value
    assert e.step == 3 and t <= e.t <= t + dt
    assert e.t == pytest.approx(t + dt / 1.6)
    assert "step 3" in str(e) and "51.25" in str(e)
