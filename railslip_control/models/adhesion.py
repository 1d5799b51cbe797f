# SPDX-License-Identifier: Apache-2.0
"""Adhesion-coefficient curves mu_a(s).

The paper's analytic curve, eq. (59)::

    mu_a(s) = 2 mu_max (s_max s)^(kappa/2) / (s_max^kappa + s^kappa),   s >= 0

is written for traction (s >= 0). Sec. 2.1 states that mu_a is anti-symmetric, so for braking
mu_a(-s) = -mu_a(s); :class:`AdhesionCurve59` implements that odd extension. The curve has its
extremum +-mu_max at s = +-s_max for every kappa > 0, tends to 0 as s -> 0 and falls off
beyond the peak (for kappa = 2 it decays like 1/s).

Slip s is dimensionless throughout railslip (0.1 means 10 %).

Both the plant (railslip_sim, as the "true" curve) and the controller (as the nominal model
mu_0 of eq. (8)) use this class; any object with ``mu(s) -> float`` and
``mu_array(s) -> ndarray`` can stand in for it (the TSK fuzzy model does).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from railslip_control.checks import check_positive


@dataclass(frozen=True, slots=True)  # slots: mu() runs in every control step (xi_f) and plant evaluation, and a
class AdhesionCurve59:  # slotted field reads faster than a plain frozen dataclass's (or one with a __dict__)
    """Eq. (59), anti-symmetric.

    Attributes
    ----------
    mu_max : float
        Peak adhesion coefficient [-] (dry rail ~0.3-0.4, wet ~0.1-0.2).
    s_max : float
        Slip at the peak [-], > 0.
    kappa : float
        Shape exponent [-], > 0. The paper uses kappa = 2.
    """

    mu_max: float = 0.4
    s_max: float = 0.12
    kappa: float = 2.0
    _kappa2_terms: tuple[float, float] = field(init=False, repr=False, compare=False)
    """(2 mu_max s_max, s_max^2): the constants of (59) with kappa = 2, computed once."""

    def __post_init__(self) -> None:
        check_positive(self, ("mu_max", "s_max", "kappa"))
        object.__setattr__(self, "_kappa2_terms", (2.0 * self.mu_max * self.s_max, self.s_max * self.s_max))

    def mu(self, s: float) -> float:
        """mu_a(s) for one slip value; odd in s (eq. (59) and Sec. 2.1)."""
        a = abs(s)
        k = self.kappa
        if k == 2.0:  # the paper's case, without pow(): 2 mu_max s_max a / (s_max^2 + a^2)
            two_mu_s, s_max2 = self._kappa2_terms
            value = two_mu_s * a / (s_max2 + a * a)
        else:
            value = 2.0 * self.mu_max * (self.s_max * a) ** (0.5 * k) / (self.s_max**k + a**k)
        return value if s >= 0.0 else -value

    def mu_array(self, s: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`mu`."""
        s = np.asarray(s, dtype=float)
        a = np.abs(s)
        k = self.kappa
        value = 2.0 * self.mu_max * (self.s_max * a) ** (0.5 * k) / (self.s_max**k + a**k)
        return np.sign(s) * value

    def peak(self) -> tuple[float, float]:
        """(s at the peak, mu at the peak) for traction: (s_max, mu_max)."""
        return self.s_max, self.mu_max
