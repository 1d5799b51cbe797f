# SPDX-License-Identifier: Apache-2.0
"""The hindsight-optimal reference (issue 14; beyond the paper, non-realisable): the torque command
sequence u_k in [-T_max, T_max], one per control period, that maximises a run's utilisation exactly
as the suite computes it (:func:`railslip_sim.evaluation.adhesion_loss.window_utilisation` from
t >= 0.5 s: sum over the samples of sign(s_d) F_a / sum mu_max,true N), knowing the whole rail
schedule in advance. No controller can do better on that run with that drive: it is the real upper
bound the bang-bang bounds, the exact-model oracle and the landing bound are not (those switch once
or track a fixed slip; this one may hold any torque at any time).

The plant is the EP07 bogie exactly as the offline runner integrates it: the command held over each
period (ZOH), RK4 at the plant's sub-step with the compiled right-hand side
(:mod:`railslip_sim.plants.compiled`), the drive's lag (5), the rail read at the plant's summed clock
at the start of each period, N(t) at every RK4 stage time. The samples are the runner's (before the
period's command), so sample k depends on u_0 .. u_{k-1}.

Direct method: the commands outside a window [t_a, t_b) are a start's own (a law's or a reference's
trace); inside, a piecewise-constant command on blocks of m periods is optimised with L-BFGS-B
(scipy) under the box bounds, coarse blocks first, then refined and warm-started. The gradient is
exact for the discrete plant: the tangent of each period's RK4 map (its 3 x 3 state Jacobian and the
command column, propagated through the sub-steps and stages) and one backward (adjoint) sweep;
:func:`check_gradient` compares it with central finite differences. A run of L-BFGS-B from a start
never returns a value below the start's (it only accepts descending steps; :func:`optimise` also
keeps the start if it did), so the optimum is >= every start by construction.

Needs the EP07 plant with eq. (59) curves and ``speed_dependence: none`` (then the available force
does not depend on the commands); another plant or curve gets a ValueError.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from railslip_sim.plants import compiled

try:
    import numba
except ImportError:  # pragma: no cover - numba is in the venv; without it the reference is not available
    numba = None

__all__ = ["HindsightProblem", "LevelResult", "OptimalResult", "CommandPlayback", "optimise", "check_gradient"]


if numba is not None:
    import hashlib
    import os
    from pathlib import Path

    # numba's cache checks only the cached function's own file, and _rollout compiles compiled.py's functions
    # (_ep07_rhs_s, _normal, _mu59) into its own code: a cache keyed by this file alone ran the plant of an older
    # compiled.py after it changed. So the cache lives in a folder named after both sources, as the kernel's
    _STAMP = hashlib.sha1(b"".join(Path(f).read_bytes() for f in (__file__, compiled.__file__))).hexdigest()[:16]
    _CACHE_DIR = os.path.join(numba.config.CACHE_DIR or str(Path.home() / ".cache" / "railslip" / "numba"),
                              f"hindsight_{_STAMP}")


def _njit(func):
    if numba is None:
        return func
    saved = numba.config.CACHE_DIR  # read when the dispatcher is made (its cache locator), then put back
    numba.config.CACHE_DIR = _CACHE_DIR
    try:
        return numba.njit(cache=True, nogil=True)(func)
    finally:
        numba.config.CACHE_DIR = saved


@_njit
def _table_slope(values, dx, x):
    """d/dx of compiled._table (the odd lookup table): the slope of the segment x lies on."""
    pos = abs(x) / dx
    last = values.shape[0] - 2
    i = int(pos) if pos < last else last  # min(int(pos), last), and last for a NaN or infinite x (int(): UB)
    return (values[i + 1] - values[i]) / dx


@_njit
def _dmu59(mu_max, s_max, k, s):
    """d mu / ds of eq. (59) (even in s)."""
    a = abs(s)
    if k == 2.0:
        den = s_max * s_max + a * a
        return 2.0 * mu_max * s_max * (s_max * s_max - a * a) / (den * den)
    if a == 0.0:
        return 0.0
    g = (s_max * a) ** (0.5 * k)
    h = s_max**k + a**k
    return 2.0 * mu_max * ((0.5 * k) * g / a * h - g * k * a ** (k - 1.0)) / (h * h)


@_njit
def _params(pv, mu_max, s_max, kappa):
    """compiled.ep07_params(pv) with the period's rail curve (all three of its constants: a rail change may
    have a kappa of its own, as the kernel's rc_kappa)."""
    return (pv[0], pv[1], pv[2], pv[3], pv[4], pv[5], pv[6], pv[7], mu_max, s_max, kappa, pv[11], pv[12], pv[13],
            pv[14])


@_njit
def _force_and_grad(w, v, normal, p, out):
    """F_a = mu(s) N at (omega, v) and its gradient (d/d omega, d/dv) into out[0:2]; returns F_a."""
    r, sreg, mu_max, s_max, kappa = p[0], p[12], p[8], p[9], p[10]
    den = v if abs(v) >= sreg else math.copysign(sreg, v)
    dden = 1.0 if abs(v) >= sreg else 0.0
    s = (w * r - v) / den
    mu = compiled._mu59(mu_max, s_max, kappa, s)
    dmu = _dmu59(mu_max, s_max, kappa, s)
    out[0] = dmu * r / den * normal
    out[1] = dmu * (-1.0 - s * dden) / den * normal
    return mu * normal


@_njit
def _jac(w, v, u, normal, p, friction, resistance, jx, ju):
    """The right-hand side's Jacobian (speed_dependence none): jx[i, j] = d f_i / d x_j over
    (omega, v, T_N), ju[i] = d f_i / d u."""
    r, j, m, lag, gain = p[0], p[1], p[2], p[6], p[7]
    g = np.empty(2)
    _force_and_grad(w, v, normal, p, g)
    dfw, dfv = g[0], g[1]
    jx[0, 0] = (-r * dfw - _table_slope(friction, p[13], w)) / j
    jx[0, 1] = -r * dfv / j
    jx[0, 2] = 1.0 / j
    jx[1, 0] = dfw / m
    jx[1, 1] = (dfv - _table_slope(resistance, p[14], v)) / m
    jx[1, 2] = 0.0
    jx[2, 0] = 0.0
    jx[2, 1] = 0.0
    jx[2, 2] = -1.0 / lag if lag > 0.0 else 0.0
    ju[0] = 0.0
    ju[1] = 0.0
    ju[2] = gain / lag if lag > 0.0 else 0.0


@_njit
def _rollout(x0, t0, k0, u, mu_k, smax_k, kappa_k, weight, h, n_sub, dt, pv, friction, resistance, want_grad, a_out,
             b_out, g_out, x_out):
    """From state x0 (omega, v, T_N, distance) at clock t0 = the clock of sample k0, hold u[i] over
    period k0 + i (i < len(u)) and integrate as the plant does (compiled._ep07_rhs_s, protocol.rk4's
    arithmetic). Returns sum_i weight[i] F_a(sample k0 + i) over the samples k0 .. k0 + len(u) - 1.
    With ``want_grad`` also each period's tangent map: a_out[i] (3 x 3) = d x_{i+1} / d x_i,
    b_out[i] = d x_{i+1} / d u_i, g_out[i] = weight[i] d F_a(sample i) / d x_i; x_out[i] the state at
    sample i (len(u) + 1 rows). x0 is left at the state after the last period. With no torque lag (tau = 0)
    T_N is gamma u over the period, set at its start as EP07Bogie.before_step sets it."""
    n = u.shape[0]
    w, v, tn, d = x0[0], x0[1], x0[2], x0[3]
    t = t0
    total = 0.0
    grad2 = np.empty(2)
    jx = np.empty((3, 3))
    ju = np.empty(3)
    sen = np.empty((3, 4))
    dk = np.empty((4, 3, 4))
    dxs = np.empty((3, 4))
    for i in range(n):
        p = _params(pv, mu_k[i], smax_k[i], kappa_k[i])
        normal_t = compiled._normal(p, t)
        f = _force_and_grad(w, v, normal_t, p, grad2)
        total += weight[i] * f
        if want_grad:
            x_out[i, 0], x_out[i, 1], x_out[i, 2] = w, v, tn
            g_out[i, 0] = weight[i] * grad2[0]
            g_out[i, 1] = weight[i] * grad2[1]
            g_out[i, 2] = 0.0
            for r_ in range(3):
                for c_ in range(4):
                    sen[r_, c_] = 1.0 if r_ == c_ else 0.0
        ui = u[i]
        if p[6] == 0.0:  # tau = 0: T_N = gamma T_z from the period's start (before_step), d T_N / d u = gamma
            tn = p[7] * ui
            if want_grad:
                sen[2, 2] = 0.0
                sen[2, 3] = p[7]
        tt = t
        n_t = normal_t
        for _ in range(n_sub):
            n_half, n_end = compiled._normal(p, tt + 0.5 * h), compiled._normal(p, tt + h)
            a0, a1, a2, a3 = compiled._ep07_rhs_s(w, v, tn, ui, n_t, p, friction, resistance)
            w2, v2, t2 = w + 0.5 * h * a0, v + 0.5 * h * a1, tn + 0.5 * h * a2
            b0, b1, b2, b3 = compiled._ep07_rhs_s(w2, v2, t2, ui, n_half, p, friction, resistance)
            w3, v3, t3 = w + 0.5 * h * b0, v + 0.5 * h * b1, tn + 0.5 * h * b2
            c0, c1, c2, c3 = compiled._ep07_rhs_s(w3, v3, t3, ui, n_half, p, friction, resistance)
            w4, v4, t4 = w + h * c0, v + h * c1, tn + h * c2
            d0, d1, d2, d3 = compiled._ep07_rhs_s(w4, v4, t4, ui, n_end, p, friction, resistance)
            if want_grad:  # tangent of the four stages: dK_s = J(X_s) dX_s + J_u e_u
                for s_ in range(4):
                    if s_ == 0:
                        xs_w, xs_v, c = w, v, 0.0
                        nn = n_t
                    elif s_ == 1:
                        xs_w, xs_v, c = w2, v2, 0.5 * h
                        nn = n_half
                    elif s_ == 2:
                        xs_w, xs_v, c = w3, v3, 0.5 * h
                        nn = n_half
                    else:
                        xs_w, xs_v, c = w4, v4, h
                        nn = n_end
                    _jac(xs_w, xs_v, ui, nn, p, friction, resistance, jx, ju)
                    for r_ in range(3):
                        for c_ in range(4):
                            dxs[r_, c_] = sen[r_, c_] + (c * dk[s_ - 1, r_, c_] if s_ > 0 else 0.0)
                    for r_ in range(3):
                        for c_ in range(4):
                            acc = jx[r_, 0] * dxs[0, c_] + jx[r_, 1] * dxs[1, c_] + jx[r_, 2] * dxs[2, c_]
                            if c_ == 3:
                                acc += ju[r_]
                            dk[s_, r_, c_] = acc
                for r_ in range(3):
                    for c_ in range(4):
                        sen[r_, c_] += h / 6.0 * (dk[0, r_, c_] + 2.0 * dk[1, r_, c_] + 2.0 * dk[2, r_, c_]
                                                  + dk[3, r_, c_])
            w = w + h / 6.0 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
            v = v + h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
            tn = tn + h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
            d = d + h / 6.0 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
            tt += h
            n_t = n_end
        if want_grad:
            for r_ in range(3):
                for c_ in range(3):
                    a_out[i, r_, c_] = sen[r_, c_]
                b_out[i, r_] = sen[r_, 3]
        t = t + dt
    if want_grad:
        x_out[n, 0], x_out[n, 1], x_out[n, 2] = w, v, tn
    x0[0], x0[1], x0[2], x0[3] = w, v, tn, d  # the state after the last period
    return total


@_njit
def _adjoint(a, b, g, grad):
    """grad[i] = d J / d u_i from the tangent maps: lambda_n = 0, lambda_i = g_i + A_i^T lambda_{i+1},
    d J / d u_i = b_i . lambda_{i+1}."""
    n = b.shape[0]
    l0, l1, l2 = 0.0, 0.0, 0.0
    for i in range(n - 1, -1, -1):
        grad[i] = b[i, 0] * l0 + b[i, 1] * l1 + b[i, 2] * l2
        n0 = g[i, 0] + a[i, 0, 0] * l0 + a[i, 1, 0] * l1 + a[i, 2, 0] * l2
        n1 = g[i, 1] + a[i, 0, 1] * l0 + a[i, 1, 1] * l1 + a[i, 2, 1] * l2
        n2 = g[i, 2] + a[i, 0, 2] * l0 + a[i, 1, 2] * l1 + a[i, 2, 2] * l2
        l0, l1, l2 = n0, n1, n2


class CommandPlayback:
    """A 'law' that plays a fixed command sequence (one per period) in
    :func:`~railslip_sim.scenarios.runner.run_closed_loop`, so that a command sequence is scored
    by the runner and the suite's own figures. Past its end it holds the last command."""

    uses_acceleration = False

    def __init__(self, commands_nm, model) -> None:
        self.commands = np.asarray(commands_nm, dtype=float)
        self.model = model
        self.k = 0
        self.t_nd = math.nan
        self.status = "tracking"
        self.safety_wheel_speed_rad_s = math.nan

    def adaptive_state(self):
        return (math.nan,) * 6

    def step(self, omega_rad_s, v_m_s, torque_nm, s_d, dt_s, accel_m_s2=0.0, s_d_rate_1_s=0.0):
        u = float(self.commands[min(self.k, len(self.commands) - 1)])
        self.k += 1
        return u


@dataclass
class HindsightProblem:
    """One run's schedule as the plant integrates it: the clock, rail curve and normal-force terms
    of every period, and the weights of the suite's utilisation (1 / sum of the available force
    over the samples t >= t_from, times sign(s_d))."""

    plant: object
    n: int
    dt_s: float
    torque_max_nm: float
    t_from_s: float = 0.5
    sign: float = 1.0  # sign(s_d): +1 traction, -1 braking (the suite's sign(s_d) F_a)
    clock: np.ndarray = field(init=False)
    mu_k: np.ndarray = field(init=False)
    smax_k: np.ndarray = field(init=False)
    weight: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        from railslip_control.models.adhesion import AdhesionCurve59
        from railslip_sim.plants.ep07_bogie import NO_SPEED_DEPENDENCE

        p = self.plant.params
        if getattr(p, "speed_dependence", None) != NO_SPEED_DEPENDENCE or not callable(getattr(p, "curve_at", None)):
            raise ValueError("HindsightProblem: needs the EP07 plant with speed_dependence none "
                             "(then the available force does not depend on the commands)")
        if numba is None:
            raise ValueError("HindsightProblem: needs numba (the compiled plant)")
        clock = np.empty(self.n)
        t = self.plant.t_s
        curves = []
        for k in range(self.n):  # the plant's own summed clock, as run_closed_loop advances it
            clock[k] = t
            c = p.curve_at(t)
            if type(c) is not AdhesionCurve59:
                raise ValueError("HindsightProblem: needs eq. (59) rail curves")
            curves.append(c)
            t = t + self.dt_s
        self.clock = clock
        self.mu_k = np.array([c.mu_max for c in curves])
        self.smax_k = np.array([c.s_max for c in curves])
        self.kappa_k = np.array([c.kappa for c in curves])
        avail = np.array([p.peak(c, 0.0)[1] * p.normal_force(tk) for c, tk in zip(curves, clock)])
        inside = clock >= self.t_from_s
        self.weight = np.where(inside, math.copysign(1.0, self.sign) / avail[inside].sum(), 0.0)
        self.x0 = np.array(self.plant.x, dtype=float)
        packed = compiled.ep07_pack(p, p.curve_at(0.0))
        if packed is None:
            raise ValueError("HindsightProblem: the compiled plant does not cover these parameters")
        self.pv, self.friction, self.resistance = packed
        self.n_sub, self.h = _substeps(self.dt_s, p.plant_step_s)

    @classmethod
    def from_scenario(cls, cfg, torque_max_nm: float = 80_000.0) -> "HindsightProblem":
        """For a loaded scenario (:func:`railslip_sim.scenarios.loader.load_scenario`): its plant, reset
        as the runner's caller resets it, its period and duration."""
        sc = cfg.scenario
        if sc.stop_below_m_s is not None or any(s * sc.slip_profile.points[0][1] <= 0.0 for _, s in sc.slip_profile.points):
            raise ValueError("HindsightProblem.from_scenario: needs a run of fixed length with s_d of one sign")
        return cls(cfg.make_plant(), int(round(sc.duration_s / sc.control_period_s)), sc.control_period_s,
                   torque_max_nm, sign=sc.slip_profile.points[0][1])

    # -- evaluation ---------------------------------------------------------------------------------
    def state_at(self, commands_nm, k: int) -> np.ndarray:
        """The state (omega, v, T_N, distance) at sample k after commands[0:k]."""
        if not k:
            return self.x0.copy()
        return self._roll(self.x0, 0, np.asarray(commands_nm[:k], dtype=float), False)[2]

    def _roll(self, x, k0, u, want_grad):
        n = u.shape[0]
        if want_grad:
            a, b, g, xs = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n + 1, 3))
        else:
            a = b = g = np.empty((1, 3, 3))[:0]
            b = g = np.empty((0, 3))
            xs = np.empty((1, 3))
        x_in = x.copy()
        total = _rollout(x_in, self.clock[k0], k0, u, self.mu_k[k0:k0 + n], self.smax_k[k0:k0 + n],
                         self.kappa_k[k0:k0 + n], self.weight[k0:k0 + n], self.h, self.n_sub, self.dt_s, self.pv, self.friction,
                         self.resistance, want_grad, a, b, g, xs)
        return total, (a, b, g, xs), x_in

    def utilisation(self, commands_nm) -> float:
        """The run's utilisation for a whole command sequence (n commands), computed on the compiled
        plant (the same figure as the runner's traces give, to rounding: :meth:`score`)."""
        u = np.asarray(commands_nm, dtype=float)
        if u.shape != (self.n,):
            raise ValueError(f"HindsightProblem.utilisation: {self.n} commands expected, got {u.shape}")
        return self._roll(self.x0, 0, u, False)[0]

    def head(self, commands_nm, k0: int) -> tuple[float, np.ndarray]:
        """(the utilisation's part from the samples before k0, the state at sample k0) after
        commands[0:k0]."""
        if not k0:
            return 0.0, self.x0.copy()
        value, _, x = self._roll(self.x0, 0, np.asarray(commands_nm[:k0], dtype=float), False)
        return value, x

    def value_and_gradient(self, commands_nm, k0: int = 0, head=None):
        """(utilisation, d utilisation / d u_k for k >= k0) with exact discrete gradients; ``head``
        (from :meth:`head`, for these commands' first k0) saves re-integrating them."""
        u = np.asarray(commands_nm, dtype=float)
        value0, x = self.head(u, k0) if head is None else head
        tail, (a, b, g, _xs), _ = self._roll(x, k0, u[k0:], True)
        grad = np.empty(self.n - k0)
        _adjoint(a, b, g, grad)
        return value0 + tail, grad

    def score(self, commands_nm, cfg) -> dict:
        """The commands through :func:`run_closed_loop` (the runner's own loop) and the suite's figures
        of the traces: utilisation over the run and in the drop second (``traces`` included)."""
        from railslip_control.runtime.parameters import load_params_file, make_law
        from railslip_control.paths import config_dir
        from railslip_sim.evaluation.adhesion_loss import window_utilisation
        from railslip_sim.scenarios.runner import run_closed_loop

        law = make_law(load_params_file(config_dir() / "ep07_theorem3_cfb.yaml"))
        traces = run_closed_loop(cfg.make_plant(), CommandPlayback(commands_nm, law.model), cfg.scenario)
        drop = cfg.plant.rail_changes[0].t_s if cfg.plant.rail_changes else 0.0
        return {"utilisation_run": window_utilisation(traces, self.t_from_s),
                "utilisation_drop_second": window_utilisation(traces, drop, drop + 1.0), "traces": traces}


def _substeps(dt_s: float, max_step_s: float) -> tuple[int, float]:
    from railslip_sim.plants.protocol import substeps

    return substeps(dt_s, max_step_s)


@dataclass(frozen=True)
class LevelResult:
    """One L-BFGS-B run of :func:`optimise`: its start (a name, or ``"<block> ms from <block> ms"`` for
    a warm start), block length [periods], the utilisation reached, iterations, evaluations, the
    projected gradient's max norm at the end (d percent / d (u / T_max), per block) and the message."""

    start: str
    block: int
    utilisation: float
    iterations: int
    evaluations: int
    projected_gradient: float
    message: str


@dataclass(frozen=True)
class OptimalResult:
    """The best command sequence found, its utilisation, every start's utilisation, the runs."""

    commands_nm: np.ndarray
    utilisation: float
    start_utilisations: dict
    levels: tuple[LevelResult, ...]
    window: tuple[int, int]


def _projected_gradient(x, g, lo=-1.0, hi=1.0) -> float:
    """max |projected gradient| of a minimisation with box bounds (0 at a KKT point)."""
    pg = np.where((x <= lo) & (g > 0), 0.0, np.where((x >= hi) & (g < 0), 0.0, g))
    return float(np.max(np.abs(pg))) if pg.size else 0.0


class _Level:
    """The window [k0, k1) cut in blocks of m periods; commands outside it are ``base``'s."""

    def __init__(self, problem, base, k0, k1, m):
        self.problem, self.base, self.k0, self.k1, self.m = problem, base, k0, k1, m
        self.nb = -(-(k1 - k0) // m)
        self.idx = np.minimum(np.arange(k1 - k0) // m, self.nb - 1)
        self.counts = np.bincount(self.idx, minlength=self.nb)
        self.head = problem.head(base, k0)

    def project(self, commands_nm):
        """Block means of a whole command sequence's window, in units of T_max."""
        w = np.asarray(commands_nm[self.k0:self.k1], dtype=float) / self.problem.torque_max_nm
        return np.clip(np.bincount(self.idx, weights=w, minlength=self.nb) / self.counts, -1.0, 1.0)

    def expand(self, p):
        u = self.base.copy()
        u[self.k0:self.k1] = self.problem.torque_max_nm * p[self.idx]
        return u

    def fun(self, p):
        value, grad = self.problem.value_and_gradient(self.expand(p), self.k0, self.head)
        gb = np.bincount(self.idx, weights=grad[:self.k1 - self.k0], minlength=self.nb) * self.problem.torque_max_nm
        return -value * 100.0, -gb * 100.0

    def run(self, p0, name, max_iter, tol):
        from scipy.optimize import minimize

        res = minimize(self.fun, np.clip(p0, -1.0, 1.0), jac=True, method="L-BFGS-B", bounds=[(-1.0, 1.0)] * self.nb,
                       options={"maxiter": max_iter, "ftol": tol, "gtol": 1e-10, "maxcor": 30})
        f, g = self.fun(res.x)
        return self.expand(res.x), -f / 100.0, LevelResult(name, self.m, -f / 100.0, int(res.nit), int(res.nfev),
                                                           _projected_gradient(res.x, g), str(res.message))


def optimise(problem: HindsightProblem, starts: dict, window_s: tuple[float, float | None] = (2.4, None),
             blocks=(20, 10, 5, 2, 1), max_iter: int = 300, tol: float = 1e-13) -> OptimalResult:
    """The hindsight-optimal commands from several starts (``{name: a whole command sequence}``, e.g. a
    law's and the references' traces). In the window [t_a, t_b) (t_b None: the run's end; at the
    plant's clock) the command is piecewise constant on blocks of ``blocks[0]`` periods, optimised by
    L-BFGS-B from each start's block means; the best of these is refined through ``blocks[1:]``, each
    level warm-started from the previous one. Outside the window every candidate keeps the commands of
    the start it came from. If the refined optimum is below a start's own utilisation, the finest
    level is also run from that start itself; so the result is >= every start (asserted)."""
    if not starts:
        raise ValueError("optimise: at least one start")
    t_max = problem.torque_max_nm
    starts = {k: np.clip(np.asarray(v, dtype=float), -t_max, t_max) for k, v in starts.items()}
    for name, u in starts.items():
        if u.shape != (problem.n,):
            raise ValueError(f"optimise: start {name!r} needs {problem.n} commands, got {u.shape}")
    t_a, t_b = window_s
    k0 = int(np.searchsorted(problem.clock, t_a - 1e-9))
    k1 = problem.n if t_b is None else int(np.searchsorted(problem.clock, t_b - 1e-9))
    values = {name: problem.utilisation(u) for name, u in starts.items()}
    levels = []
    coarse = []
    for name, u in starts.items():
        lv = _Level(problem, u, k0, k1, blocks[0])
        cand, value, rec = lv.run(lv.project(u), name, max_iter, tol)
        levels.append(rec)
        coarse.append((value, name, cand))
    best_value, best_name, best_u = max(coarse, key=lambda c: c[0])
    base = starts[best_name]
    prev_m = blocks[0]
    for m in blocks[1:]:
        lv = _Level(problem, base, k0, k1, m)
        cand, value, rec = lv.run(lv.project(best_u), f"{m} ms from {prev_m} ms ({best_name})", max_iter, tol)
        levels.append(rec)
        if value >= best_value:
            best_value, best_u = value, cand
        prev_m = m
    for name, u in starts.items():
        if values[name] > best_value:  # the refined chain did not beat this start: from the start itself
            lv = _Level(problem, u, k0, k1, blocks[-1])
            cand, value, rec = lv.run(lv.project(u), f"{name} at {blocks[-1]} ms", max_iter, tol)
            levels.append(rec)
            if value > best_value:
                best_value, best_u = value, cand
    top = max(values, key=values.get)
    if values[top] > best_value:  # only by rounding (u / T_max * T_max): the start itself is a candidate
        best_value, best_u = values[top], starts[top].copy()
    assert best_value >= max(values.values())
    return OptimalResult(best_u, best_value, values, tuple(levels), (k0, k1))


def check_gradient(problem: HindsightProblem, commands_nm, indices, k0: int = 0, step_nm: float = 1.0):
    """(adjoint, central finite-difference) d utilisation / d u_k for the given period indices."""
    u = np.asarray(commands_nm, dtype=float)
    _, grad = problem.value_and_gradient(u, k0)
    fd = []
    for k in indices:
        up, dn = u.copy(), u.copy()
        up[k] += step_nm
        dn[k] -= step_nm
        fd.append((problem.utilisation(up) - problem.utilisation(dn)) / (2.0 * step_nm))
    return np.array([grad[k - k0] for k in indices]), np.array(fd)
