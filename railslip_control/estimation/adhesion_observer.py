# SPDX-License-Identifier: Apache-2.0
"""Adhesion observer and peak-seeking slip reference (beyond the paper, issue 14).

Observer: an unknown-input observer on the wheel's torque balance (1), with the adhesion force
F_a the unknown input, modelled as constant between samples::

    d omega_hat/dt = (T_N - R F_hat - T_f0(omega)) / J + l_1 (omega - omega_hat)
    d F_hat/dt     = -l_2 (omega - omega_hat)

The estimation errors obey e'' + l_1 e' + (R/J) l_2 e = 0: with both poles at -p,
l_1 = 2 p and l_2 = p^2 J / R (``bandwidth_rad_s`` = p). mu_hat = F_hat / N_0 (the normal force's
oscillation is not known to the controller and shows in mu_hat). Forward Euler at the control
period; restarts (F_hat from the torque balance with d omega/dt = 0) on every invalid sample.

Peak seeking (``s_d_mode: peak_seeking``): extremum seeking on mu_hat(s). The reference is
s_ref = s* + a sin(2 pi f t) (a = ``dither``, f = ``dither_hz``); the slope dmu/ds is estimated by
demodulation, g = LPF(HPF(mu_hat) sin(2 pi f t)) 2 / a, and s* climbs it:
ds*/dt = k (g - g_margin), |ds*/dt| <= ``rate_1_s``, s* in [``s_min``, ``s_max``] (signed as s_d:
braking seeks the negative peak). g_margin > 0 holds the operating point a set margin before
the peak (on the rising side).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from railslip_control.checks import check_positive
from railslip_control.models.nominal_models import NominalModel

FIXED = "fixed"
PEAK_SEEKING = "peak_seeking"
S_D_MODES = (FIXED, PEAK_SEEKING)


@dataclass(frozen=True)
class PeakSeekingSettings:
    mode: str = FIXED
    bandwidth_rad_s: float = 200.0  # observer poles p [rad/s]
    dither: float = 0.004  # a [-]
    dither_hz: float = 8.0  # f [Hz]
    gain: float = 0.5  # k [1/s per unit slope]
    slope_margin: float = 0.0  # g_margin [-]
    rate_1_s: float = 0.1  # |ds*/dt| limit [1/s]
    s_min: float = 0.02
    s_max: float = 0.2

    def __post_init__(self) -> None:
        if self.mode not in S_D_MODES:
            raise ValueError(f"s_d_mode must be one of {', '.join(S_D_MODES)}; got {self.mode!r}")
        check_positive(self, ("bandwidth_rad_s", "dither", "dither_hz", "gain", "rate_1_s", "s_min", "s_max"))
        check_positive(self, ("slope_margin",), allow_zero=True)
        if self.s_max <= self.s_min:
            raise ValueError("peak seeking: s_max must exceed s_min")


class AdhesionObserver:
    """mu_hat and F_hat from the wheel's torque balance (module docstring)."""

    def __init__(self, model: NominalModel, bandwidth_rad_s: float) -> None:
        self.model = model
        self.bandwidth_rad_s = bandwidth_rad_s
        self.reset()

    def reset(self) -> None:
        self.omega_hat = math.nan
        self.force_n = math.nan
        self.mu = math.nan

    def step(self, omega_rad_s: float, torque_nm: float, dt_s: float) -> float:
        m = self.model
        if not (math.isfinite(omega_rad_s) and math.isfinite(torque_nm) and dt_s > 0.0):
            self.reset()
            return self.mu
        r, j = m.wheel_radius_m, m.wheel_inertia_kg_m2
        friction = m.friction_coeff_nm_s_rad * omega_rad_s
        if not math.isfinite(self.force_n):
            self.omega_hat, self.force_n = omega_rad_s, (torque_nm - friction) / r
        p = self.bandwidth_rad_s
        e = omega_rad_s - self.omega_hat
        self.omega_hat += dt_s * ((torque_nm - r * self.force_n - friction) / j + 2.0 * p * e)
        self.force_n -= dt_s * p * p * j / r * e
        self.mu = self.force_n / m.n0
        return self.mu


class PeakSeeker:
    """The peak-seeking reference of the module docstring; ``step`` returns (s_ref, ds_ref/dt)."""

    def __init__(self, model: NominalModel, settings: PeakSeekingSettings) -> None:
        self.settings = settings
        self.observer = AdhesionObserver(model, settings.bandwidth_rad_s)
        self.reset()

    def reset(self) -> None:
        self.observer.reset()
        self.s_star = math.nan
        self.slope = 0.0
        self.t_s = 0.0
        self._hp_state = math.nan
        self._mu_prev = math.nan

    def start(self, s_star: float) -> None:
        """Restart the seeking from |s*| = ``s_star`` (clipped to [s_min, s_max]) instead of |s_d|:
        the re-adhesion supervisor's hand-back starts it at its recovery reference."""
        self.reset()
        self.s_star = min(max(abs(s_star), self.settings.s_min), self.settings.s_max)

    def step(self, omega_rad_s: float, torque_nm: float, s_d: float, s_d_rate_1_s: float,
             dt_s: float) -> tuple[float, float]:
        st = self.settings
        if st.mode != PEAK_SEEKING:
            return s_d, s_d_rate_1_s
        mu = self.observer.step(omega_rad_s, torque_nm, dt_s)
        sign = 1.0 if s_d >= 0.0 else -1.0
        if not (math.isfinite(mu) and math.isfinite(s_d)):
            self.reset()
            return s_d, s_d_rate_1_s
        if not math.isfinite(self._hp_state):
            if not math.isfinite(self.s_star):
                self.s_star = min(max(abs(s_d), st.s_min), st.s_max)
            self._hp_state, self._mu_prev = 0.0, sign * mu
        w = 2.0 * math.pi * st.dither_hz
        # high-pass of mu (first order at f/2), demodulated, low-passed (first order at f/4)
        mu_s = sign * mu
        alpha_hp = 1.0 / (1.0 + 0.5 * w * dt_s / 2.0)
        self._hp_state = alpha_hp * (self._hp_state + mu_s - self._mu_prev)
        self._mu_prev = mu_s
        raw = self._hp_state * math.sin(w * self.t_s) * 2.0 / st.dither
        self.slope += (raw - self.slope) * min(1.0, dt_s * w / 4.0)
        rate = max(-st.rate_1_s, min(st.rate_1_s, st.gain * (self.slope - st.slope_margin)))
        self.s_star = min(max(self.s_star + rate * dt_s, st.s_min), st.s_max)
        self.t_s += dt_s
        ref = self.s_star + st.dither * math.sin(w * self.t_s)
        return sign * ref, sign * (rate + st.dither * w * math.cos(w * self.t_s))
