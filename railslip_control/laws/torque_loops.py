# SPDX-License-Identifier: Apache-2.0
"""The torque loops: how the desired torque T_Nd becomes the command T_z.

Four variants, shared by the slip and the slip-velocity families:

=====================  ==============================  ===========================  ==========
class                  slip tracking                   slip-velocity tracking       tau, gamma
=====================  ==============================  ===========================  ==========
TorqueInput            T_z = T_Nd from (16)            T_z = T_Nd from (49)         (T_N input)
KnownLag               (20), alpha (22): Theorem 1     (51): Theorem 4              known
AdaptiveLag            (27)-(32): Theorem 2            (53), (54): Theorem 5        unknown
CommandFilter          (34)-(39): Theorem 3            (55), (56): Theorem 6        unknown
=====================  ==============================  ===========================  ==========

Discrete-time implementation (sampling period dt_s, all loops):

- The first-order filters are advanced with their exact zero-order-hold solution,
  ``y <- T_Nd + (y - T_Nd) exp(-b dt)``, so any filter bandwidth b is stable at any dt.
- The command filter (34) is such a filter with b = beta, state z, started at z(0) = T_Nd(0).
- What stands for dT_Nd/dt in Theorems 1, 2, 4, 5 is the filtered ("dirty") derivative
  ``b_d (T_Nd - y)`` of the same filter with b = derivative_filter_rad_s: the derivative of
  T_Nd seen through a first-order low-pass of bandwidth b_d. It is re-started at y = T_Nd (zero
  derivative) whenever the controller (re-)enters the velocity band.
- The adaptive parameter a = [a_1, a_2] (Theorems 2, 3, 5, 6) starts at [1, 1], its value when
  tau_0 = tau and gamma_0 = gamma (then 1/c_2 = 1 and c_1/c_2 = 1, eq. (27)-(28)).
"""

from __future__ import annotations

import math

from railslip_control.laws.settings import Gains


class FirstOrderFilter:
    """dy/dt = b (u - y), advanced exactly for piecewise-constant u (ZOH)."""

    def __init__(self, bandwidth_rad_s: float) -> None:
        self.bandwidth_rad_s = bandwidth_rad_s
        self.y = 0.0
        self._dt_s = -1.0
        self._decay = 0.0

    def reset(self, y: float) -> None:
        self.y = y

    def rate(self, u: float) -> float:
        """b (u - y): the filter's derivative, the filtered derivative of u."""
        return self.bandwidth_rad_s * (u - self.y)

    def advance(self, u: float, dt_s: float) -> None:
        if dt_s != self._dt_s:
            self._dt_s = dt_s
            self._decay = math.exp(-self.bandwidth_rad_s * dt_s)
        self.y = u + (self.y - u) * self._decay


class TorqueInput:
    """T_N is the input: T_z = T_Nd ((16) or (49) alone, no torque loop).

    Valid when the torque-generation lag (5) is negligible against the slip dynamics.
    """

    name = "torque_input"
    adapts_a = False

    def __init__(self, gains: Gains) -> None:
        self.gains = gains

    def reset(self, t_nd: float) -> None:
        pass

    def command(self, t_nd: float, torque_nm: float, alpha: float, a: list[float]):
        """Return (T_z, torque error e_T = T_N - T_Nd, regressor for a: None)."""
        return t_nd, torque_nm - t_nd, None

    def advance(self, t_nd: float, dt_s: float) -> None:
        pass

    @property
    def filter_state(self) -> float:
        return math.nan


class KnownLag(TorqueInput):
    """Eq. (20)/(51), tau and gamma known (Theorems 1 and 4); tau = tau_0, gamma = gamma_0::

        T_z = (tau/gamma) (dT_Nd/dt + (1/tau)(T_Nd + e_T) - K_T e_T + alpha),  e_T = T_N - T_Nd

    dT_Nd/dt is the filtered derivative of the module docstring.
    """

    name = "known_lag"

    def __init__(self, gains: Gains) -> None:
        super().__init__(gains)
        self.derivative = FirstOrderFilter(gains.derivative_filter_rad_s)

    def reset(self, t_nd: float) -> None:
        self.derivative.reset(t_nd)

    def command(self, t_nd: float, torque_nm: float, alpha: float, a: list[float]):
        g = self.gains
        e_t = torque_nm - t_nd
        t_nd_rate = self.derivative.rate(t_nd)
        t_z = g.tau0_s / g.gamma0 * (t_nd_rate + torque_nm / g.tau0_s - g.k_t * e_t + alpha)
        return t_z, e_t, None

    def advance(self, t_nd: float, dt_s: float) -> None:
        self.derivative.advance(t_nd, dt_s)

    @property
    def filter_state(self) -> float:
        return self.derivative.y


class AdaptiveLag(KnownLag):
    """Eqs. (27)-(32)/(53)-(54), tau and gamma unknown (Theorems 2 and 5)::

        xi_T = [-dT_Nd/dt, -p_1 (T_Nd + e_T)]                      (29)
        T_z  = (1/p_2) (-a^T xi_T - K_T e_T + alpha)                (30)/(53)
        da/dt = e_T Upsilon xi_T - sigma ||e|| Upsilon a           (32)/(54)
    """

    name = "adaptive_lag"
    adapts_a = True

    def command(self, t_nd: float, torque_nm: float, alpha: float, a: list[float]):
        g = self.gains
        e_t = torque_nm - t_nd
        xi_t = (-self.derivative.rate(t_nd), -g.p1 * torque_nm)
        t_z = (-(a[0] * xi_t[0] + a[1] * xi_t[1]) - g.k_t * e_t + alpha) / g.p2
        return t_z, e_t, xi_t


class CommandFilter(TorqueInput):
    """Eqs. (34)-(39)/(55)-(56), command filtering, tau and gamma unknown (Theorems 3 and 6)::

        dz/dt = -beta (z - T_Nd),  z(0) = T_Nd(0)                  (34)
        e_FT  = T_N - z
        xi_FT = [beta (z - T_Nd), -p_1 (z + e_FT)]                 (36)
        T_z   = (1/p_2) (-a^T xi_FT - K_FT e_FT + alpha)            (37)/(55)
        da/dt = e_FT Upsilon xi_FT - sigma ||e|| Upsilon a         (39)/(56)

    No derivative of T_Nd is needed.
    """

    name = "command_filter"
    adapts_a = True

    def __init__(self, gains: Gains) -> None:
        super().__init__(gains)
        self.filter = FirstOrderFilter(gains.beta)
        # p_1, p_2 of (27), beta and K_FT read once (the loop is rebuilt on retune; command() runs every step)
        self.p1, self.p2, self.beta, self.k_ft = gains.p1, gains.p2, gains.beta, gains.k_ft
        self._decay_dt_s, self._decay = -1.0, 0.0  # exp(-beta dt) of (34) for the last dt

    def reset(self, t_nd: float) -> None:
        self.filter.reset(t_nd)

    def command(self, t_nd: float, torque_nm: float, alpha: float, a: list[float]):
        z = self.filter.y
        e_ft = torque_nm - z
        xi_1, xi_2 = self.beta * (z - t_nd), -self.p1 * torque_nm  # xi_FT of (36)
        a_1, a_2 = a
        t_z = (-(a_1 * xi_1 + a_2 * xi_2) - self.k_ft * e_ft + alpha) / self.p2
        return t_z, e_ft, (xi_1, xi_2)

    def advance(self, t_nd: float, dt_s: float) -> None:
        """(34) over one sample, exact ZOH: z <- T_Nd + (z - T_Nd) exp(-beta dt) (FirstOrderFilter.advance
        written out: one call less a step)."""
        if dt_s != self._decay_dt_s:
            self._decay_dt_s, self._decay = dt_s, math.exp(-self.filter.bandwidth_rad_s * dt_s)
        f = self.filter
        f.y = t_nd + (f.y - t_nd) * self._decay

    @property
    def filter_state(self) -> float:
        return self.filter.y


class SecondOrderCommandFilter(CommandFilter):
    """The command filter (34) of second order (beyond the paper, issue 13): Theorems 3 and 6 with
    ``gains.command_filter_pair_rad_s`` = w > 0 and damping ``gains.command_filter_damping`` = zeta
    in place of beta::

        d^2 z/dt^2 = -2 zeta w dz/dt - w^2 (z - T_Nd),  z(0) = T_Nd(0), dz/dt(0) = 0
        e_FT  = T_N - z
        xi_FT = [-dz/dt, -p_1 (z + e_FT)]                          (36) with beta (z - T_Nd) = -dz/dt
        T_z, da/dt as (37)/(55), (39)/(56)

    With the paper's first-order filter, dz/dt = beta (T_Nd - z) passes T_Nd's sample-to-sample
    noise to the command with gain tau_0 beta (flat above beta); here dz/dt is a state of the filter
    and its gain from T_Nd falls as w^2/omega above w, at a phase lag of ~2 zeta omega/w well below
    w (first order: ~omega/beta). Assumes the noise in T_Nd (from the measured slip) sits above the
    loop's crossover. Discretised exactly for T_Nd held over the sample (the 2 x 2 transition
    matrix of (e = z - T_Nd, dz/dt), computed once per dt). A live retune keeps z and restarts
    dz/dt at 0.
    """

    name = "second_order_command_filter"

    def __init__(self, gains: Gains) -> None:
        super().__init__(gains)
        self.rate = 0.0  # dz/dt [N m/s]
        self._dt_s = -1.0
        self._phi = (1.0, 0.0, 0.0, 1.0)

    def reset(self, t_nd: float) -> None:
        self.filter.reset(t_nd)
        self.rate = 0.0

    def command(self, t_nd: float, torque_nm: float, alpha: float, a: list[float]):
        z = self.filter.y
        e_ft = torque_nm - z
        xi_ft = (-self.rate, -self.p1 * torque_nm)
        t_z = (-(a[0] * xi_ft[0] + a[1] * xi_ft[1]) - self.gains.k_ft * e_ft + alpha) / self.p2
        return t_z, e_ft, xi_ft

    @staticmethod
    def transition(w: float, zeta: float, h: float) -> tuple[float, float, float, float]:
        """exp(A h) for A = [[0, 1], [-w^2, -2 zeta w]], 0 < zeta <= 1, as (phi11, phi12, phi21, phi22)."""
        decay = math.exp(-zeta * w * h)
        if zeta >= 1.0:
            return ((1.0 + w * h) * decay, h * decay, -w * w * h * decay, (1.0 - w * h) * decay)
        wd = w * math.sqrt(1.0 - zeta * zeta)
        c, sn = math.cos(wd * h), math.sin(wd * h)
        return ((c + zeta * w / wd * sn) * decay, sn / wd * decay, -w * w / wd * sn * decay,
                (c - zeta * w / wd * sn) * decay)

    def advance(self, t_nd: float, dt_s: float) -> None:
        if dt_s != self._dt_s:
            self._dt_s = dt_s
            self._phi = self.transition(self.gains.command_filter_pair_rad_s, self.gains.command_filter_damping, dt_s)
        p11, p12, p21, p22 = self._phi
        e = self.filter.y - t_nd
        r = self.rate
        self.filter.y = t_nd + p11 * e + p12 * r
        self.rate = p21 * e + p22 * r


class BoundedCommandFilter(CommandFilter):
    """The command filter (34) bounded to what the drive can deliver (beyond the paper, issue 14).

    The paper's filter follows any T_Nd at any rate; with |T_z| <= T_max and the lag (5) the
    actual torque cannot, so once the drive saturates e_FT grows and the cascade turns into a relay
    with the lag inside it. Here, per sample of dt:

        T_Nd  <- clip(T_Nd, -gamma_0 T_max, gamma_0 T_max)                 (magnitude)
        z+    =  T_Nd + (z - T_Nd) exp(-beta dt)                           (34), exact ZOH
        dz/dt in rho [(-gamma_0 T_max - T_N), (gamma_0 T_max - T_N)] / tau_0  (rate)

    i.e. z moves no faster than the lag (5) lets T_N move under the largest command, times the
    margin rho = ``filter_rate_margin`` (< 1 leaves the feedback K_FT e_FT some authority). In
    xi_FT of (36) the first entry beta (z - T_Nd) = -dz/dt becomes -dz/dt of the bounded filter,
    so (37) still cancels the filter's actual motion.
    """

    name = "bounded_command_filter"

    def __init__(self, gains: Gains, torque_max_nm: float) -> None:
        super().__init__(gains)
        self.torque_max_nm = torque_max_nm
        self._next = math.nan

    def bound(self, t_nd: float) -> float:
        lim = self.gains.gamma0 * self.torque_max_nm
        return min(max(t_nd, -lim), lim)

    def _planned(self, t_nd: float, torque_nm: float, dt_s: float) -> float:
        """z at the next sample: the exact filter step, rate-limited."""
        g = self.gains
        z = self.filter.y
        lim = g.gamma0 * self.torque_max_nm
        free = t_nd + (z - t_nd) * math.exp(-g.beta * dt_s)
        rho = g.filter_rate_margin / g.tau0_s
        lo, hi = z + rho * (-lim - torque_nm) * dt_s, z + rho * (lim - torque_nm) * dt_s
        return min(max(free, min(lo, z)), max(hi, z))

    def command_dt(self, t_nd: float, torque_nm: float, alpha: float, a: list[float], dt_s: float):
        """(37) with the bounded filter's rate: (T_z, e_FT, xi_FT)."""
        g = self.gains
        z = self.filter.y
        self._next = self._planned(t_nd, torque_nm, dt_s)
        z_rate = (self._next - z) / dt_s
        e_ft = torque_nm - z
        xi_ft = (-z_rate, -g.p1 * torque_nm)
        t_z = (-(a[0] * xi_ft[0] + a[1] * xi_ft[1]) - g.k_ft * e_ft + alpha) / g.p2
        return t_z, e_ft, xi_ft

    def advance(self, t_nd: float, dt_s: float) -> None:
        self.filter.y = self._next
