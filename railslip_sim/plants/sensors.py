# SPDX-License-Identifier: Apache-2.0
"""Sensor models: what stands between a plant's true wheel speed and vehicle velocity and the
readings the controller gets. Beyond the paper (it says only "moderate (10 %) noise was added to
the measured velocity"); the scenario suite uses these to test the laws and the estimator.

Datasheet
=========

Per reading, in this order (each stage off when its parameter is 0):

=====================================  =========  ===============================================
parameter (``sensors.*``)              unit       what it does
=====================================  =========  ===============================================
wheel_speed_noise_rad_s                rad/s      std of additive Gaussian noise on omega
wheel_speed_noise_relative             -          std of Gaussian noise relative to |omega|
wheel_speed_noise_band_hz              Hz         0: white at the sampling rate; > 0: the noise is
                                                  first-order low-pass (corner f_c) Gaussian with
                                                  the same std (band-limited, coloured)
encoder_pulses_per_rev                 -          omega from an incremental encoder: pulses
                                                  counted over the sampling interval (M method),
                                                  quantum 2 pi / (PPR dt) rad/s
wheel_speed_quantum_rad_s              rad/s      omega rounded to this resolution
velocity_noise_m_s                     m/s        std of additive Gaussian noise on v
velocity_noise_relative                -          std of Gaussian noise relative to |v|
velocity_noise_band_hz                 Hz         as wheel_speed_noise_band_hz, for v
velocity_delay_s                       s          v is read this late (a speed reference with a
                                                  transport delay); the value of the latest
                                                  sample at or before t - delay
outlier_probability                    -          each omega and v reading is, with this
                                                  probability, an outlier ...
outlier_relative                       -          ... off by this fraction of its value (random
                                                  sign): 1e-3 and 0.1 = "1 in 1 000 off by 10 %"
accel_noise_m_s2                       m/s^2      std of white noise on the acceleration reading
=====================================  =========  ===============================================

Band-limited noise ``n`` is the exact discretisation of dn/dt = -2 pi f_c (n - sigma w) scaled to
a stationary std sigma: ``n_k = a n_(k-1) + sqrt(1 - a^2) sigma w_k``, ``a = exp(-2 pi f_c dt)``,
with n_0 drawn from the stationary law. Relative noise is a unit-std process times sigma |x|.

Seeding: the noise draws (white and coloured, one per channel and reading, omega first) come from
the plant's generator, so scenarios that set only the white-noise stds draw the same numbers as
before these stages existed; outliers come from a second generator seeded from the same seed, so
switching them on does not change the rest of the noise. Same seed, same readings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from railslip_control.checks import check_positive


@dataclass(frozen=True)
class SensorModel:
    """What the sensors add (see the module datasheet). Defaults: perfect sensors."""

    velocity_noise_m_s: float = 0.0
    velocity_noise_relative: float = 0.0
    wheel_speed_noise_rad_s: float = 0.0
    wheel_speed_quantum_rad_s: float = 0.0
    accel_noise_m_s2: float = 0.0
    wheel_speed_noise_relative: float = 0.0
    wheel_speed_noise_band_hz: float = 0.0
    velocity_noise_band_hz: float = 0.0
    encoder_pulses_per_rev: float = 0.0
    velocity_delay_s: float = 0.0
    outlier_probability: float = 0.0
    outlier_relative: float = 0.0

    def __post_init__(self) -> None:
        check_positive(self, tuple(f.name for f in fields(self)), allow_zero=True)
        if self.outlier_probability > 1.0:
            raise ValueError("SensorModel.outlier_probability must be <= 1")
        if self.velocity_delay_s > 10.0:
            raise ValueError("SensorModel.velocity_delay_s must be <= 10 s")


class _Coloured:
    """Unit-std Gaussian noise, white (corner 0) or first-order band-limited."""

    def __init__(self, corner_hz: float) -> None:
        self.corner_hz = corner_hz
        self.n = math.nan

    def draw(self, rng: np.random.Generator, dt_s: float) -> float:
        w = rng.standard_normal()
        if self.corner_hz <= 0.0:
            return w
        if not math.isfinite(self.n) or dt_s <= 0.0:
            self.n = w  # the first reading: from the stationary law
        else:
            a = math.exp(-2.0 * math.pi * self.corner_hz * dt_s)
            self.n = a * self.n + math.sqrt(1.0 - a * a) * w
        return self.n


_INTEGRAL = 2.0**52  # every float of at least this magnitude is an integer


def _floor(x: float):
    """math.floor; x itself from 2**52 on, where it is an integer already, and when it is NaN or infinite (a
    diverged plant's angle or speed: the reading is then what the compiled sensors give, in float
    arithmetic, not a ValueError from int() nor an integer beyond the floats)."""
    return math.floor(x) if abs(x) < _INTEGRAL else x


def _round(x: float):
    """round() to an integer, as _floor beyond 2**52 and for NaN or infinite x."""
    return round(x) if abs(x) < _INTEGRAL else x


class SensorChain:
    """The stateful part of a :class:`SensorModel`: coloured-noise states, the encoder's count,
    the delay line. One per plant; :meth:`reset` with the plant."""

    def __init__(self, model: SensorModel, seed: int) -> None:
        self.model = model
        self.reset(seed)

    def reset(self, seed: int) -> None:
        m = self.model
        self.outlier_rng = np.random.default_rng((int(seed), 0x0D7))
        self.omega_noise = _Coloured(m.wheel_speed_noise_band_hz)
        self.v_noise = _Coloured(m.velocity_noise_band_hz)
        self.last_t_s = math.nan
        self.angle_rad = 0.0
        self.last_omega = math.nan
        self.last_count = 0
        self.delay_line: list[tuple[float, float]] = []

    def measure(self, rng: np.random.Generator, t_s: float, omega_rad_s: float, v_m_s: float,
                accel_m_s2: float) -> tuple[float, float, float]:
        """(omega, v, dv/dt) as read at t_s from the true values."""
        m = self.model
        dt = t_s - self.last_t_s if math.isfinite(self.last_t_s) else 0.0
        self.last_t_s = t_s
        omega_m = self._encoder(omega_rad_s, dt) if m.encoder_pulses_per_rev > 0.0 else omega_rad_s
        w_std = m.wheel_speed_noise_rad_s + m.wheel_speed_noise_relative * abs(omega_rad_s)
        if w_std > 0.0:
            omega_m += w_std * self.omega_noise.draw(rng, dt)
        if m.wheel_speed_quantum_rad_s > 0.0:
            omega_m = m.wheel_speed_quantum_rad_s * _round(omega_m / m.wheel_speed_quantum_rad_s)
        v_read = self._delayed(t_s, v_m_s) if m.velocity_delay_s > 0.0 else v_m_s
        v_std = m.velocity_noise_m_s + m.velocity_noise_relative * abs(v_read)
        v_out = v_read + v_std * self.v_noise.draw(rng, dt) if v_std > 0.0 else v_read
        if m.accel_noise_m_s2 > 0.0:
            accel_m_s2 += m.accel_noise_m_s2 * rng.standard_normal()
        if m.outlier_probability > 0.0:
            omega_m = self._outlier(omega_m)
            v_out = self._outlier(v_out)
        return omega_m, v_out, accel_m_s2

    def _encoder(self, omega_rad_s: float, dt_s: float) -> float:
        """Pulses counted over the last interval (M method); the angle integrates the true omega
        by the trapezoid rule between readings."""
        ppr = self.model.encoder_pulses_per_rev
        if dt_s <= 0.0 or not math.isfinite(self.last_omega):
            self.last_omega = omega_rad_s
            self.last_count = _floor(self.angle_rad * ppr / (2.0 * math.pi))
            quantum = 2.0 * math.pi / ppr / 1e-3  # no interval yet: round at a nominal 1 ms
            return quantum * _round(omega_rad_s / quantum)
        self.angle_rad += 0.5 * (self.last_omega + omega_rad_s) * dt_s
        self.last_omega = omega_rad_s
        count = _floor(self.angle_rad * ppr / (2.0 * math.pi))
        pulses, self.last_count = count - self.last_count, count
        return pulses * 2.0 * math.pi / ppr / dt_s

    def _delayed(self, t_s: float, v_m_s: float) -> float:
        line = self.delay_line
        line.append((t_s, v_m_s))
        cutoff = t_s - self.model.velocity_delay_s
        while len(line) > 1 and line[1][0] <= cutoff + 1e-12:
            line.pop(0)
        return line[0][1]

    def _outlier(self, x: float) -> float:
        rng = self.outlier_rng
        if rng.random() < self.model.outlier_probability:
            return x * (1.0 + (self.model.outlier_relative if rng.random() < 0.5 else -self.model.outlier_relative))
        return x
