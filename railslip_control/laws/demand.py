# SPDX-License-Identifier: Apache-2.0
"""A driver's demand combined with slip control: the demand is applied, the slip law only limits it.

Beyond the paper (every law of Sec. 2 always tracks s_d, i.e. always runs at the adhesion limit);
issue 17. The switching rule, for one axle with demand D [N m] (traction D > 0 with s_d > 0,
braking D < 0 with s_d < 0) and the slip law's own command T_law:

    T_z = min(D, T_law)   traction (s_d > 0)        T_z = max(D, T_law)   braking (s_d < 0)

written as a command window the law is clipped to (``SlipLaw.command_window``, the mechanism the
controller core's bumpless ramp-in uses): [-T_max, D] in traction, [D, T_max] in braking (a demand
of the other sign counts as 0). The law keeps its full authority on the far side of 0: through the
torque lag τ of (5) it needs a reversed command to bring T_N down fast when a wheel runs away
(clamping the command to [0, D] was tried: on the wet patch every axle was lost, slip up to 5.7).
While the window binds (T_law beyond D) the demand is applied exactly and the law counts as
saturated, so its adaptation is frozen: θ_f, a do not wind up during the hours a driver runs at
part demand (anti-wind-up). When adhesion runs out, the law's command falls below the demand and the law is in
charge ("limiting"); when adhesion returns, its command rises to the demand and the demand takes
over again.

Why it is bumpless and cannot chatter (the min-of-two argument):

- min(D, T_law) is continuous and 1-Lipschitz in both arguments, so the applied torque moves by
  at most |ΔD| + |ΔT_law| from one step to the next, at the switch as anywhere else: there is no
  jump to chatter between. The switch itself does not change any signal.
- The law's state does not depend on whether the window bound (beyond the frozen adaptation),
  and its command is continuous in the slip, so the mode can only change where T_law crosses D.
- The *reported* mode (``limiting``) has a hysteresis: it turns on when T_law < D (1 - h) and off
  when T_law >= D (h = ``hysteresis``, default 2 %), so a T_law that hovers at D does not toggle
  the flag either. The flag is a report; the torque never reads it.

A non-finite demand is refused by :meth:`DemandRule.step` (the
caller must hold the axle, as for any rejected input).

A protective cap (``cap_nm``, beyond the paper too; the vehicle supervision of
:mod:`railslip_control.supervision.vehicle`): the window's demand side is min(|D|, cap) in the
demand's direction, and the cap may go down to -T_max (a fast cut reverses the torque to pull a
lagging T_N down). ``cap_nm = inf`` (the default) is the rule above.
"""

from __future__ import annotations

import math

from railslip_control.laws.base import SlipLaw

__all__ = ["DemandRule", "demand_window"]


def demand_window(demand_nm: float, torque_max_nm: float, braking: bool = False,
                  cap_nm: float = math.inf) -> tuple[float, float]:
    """The window [lo, hi] [N m] the law's command is clipped to under demand ``demand_nm``
    (``braking``: s_d < 0; a demand of the other sign counts as 0), with the demand side further
    limited to ``cap_nm`` in the demand's direction (cap in [-T_max, inf]: down to a full reversal)."""
    if not math.isfinite(demand_nm):
        raise ValueError(f"demand_window: non-finite demand {demand_nm!r}")
    if math.isnan(cap_nm):
        raise ValueError("demand_window: cap_nm is NaN")
    cap = max(min(cap_nm, torque_max_nm), -torque_max_nm)
    if braking:
        return (max(min(demand_nm, 0.0), -torque_max_nm, -cap), torque_max_nm)
    return (-torque_max_nm, min(max(demand_nm, 0.0), torque_max_nm, cap))


class DemandRule:
    """The demand/slip-control switching rule of the module docstring, for one axle.

    ``step(law, demand_nm, omega, v, torque, s_d, dt_s, ...)`` runs one sample of ``law`` under the
    demand and returns T_z. After a step: ``limiting`` (the hysteretic mode flag), ``law_nm`` (the
    law's own command: ±inf while it lies beyond the demand, NaN when the law did not track),
    ``switches`` (how often the flag changed).
    """

    def __init__(self, hysteresis: float = 0.02) -> None:
        if not (math.isfinite(hysteresis) and 0.0 <= hysteresis < 1.0):
            raise ValueError(f"DemandRule.hysteresis must be in [0, 1), got {hysteresis!r}")
        self.hysteresis = hysteresis
        self.limiting = False
        self.switches = 0
        self.law_nm = math.nan
        self.capped = False

    def update_mode(self, demand_nm: float, law_nm: float) -> bool:
        """The hysteretic mode flag from the demand and the law's own command (pure of the law)."""
        d = abs(demand_nm)
        t = math.copysign(1.0, demand_nm) * law_nm
        if demand_nm == 0.0:
            new = False  # nothing to limit
        elif math.isnan(t):
            new = self.limiting
        elif self.limiting:
            new = t < d
        else:
            new = t < d * (1.0 - self.hysteresis)
        if new != self.limiting:
            self.switches += 1
        self.limiting = new
        return new

    def step(self, law: SlipLaw, demand_nm: float, omega_rad_s: float, v_m_s: float, torque_nm: float,
             s_d: float, dt_s: float, accel_m_s2: float = 0.0, s_d_rate_1_s: float = 0.0,
             cap_nm: float = math.inf) -> float:
        """One sample of ``law`` under ``demand_nm``; s_d is signed as the demand (module docstring).
        ``cap_nm``: the protective cap of the module docstring (the mode flag still compares the law
        with the demand alone; ``capped`` says whether the cap bound this sample)."""
        if not math.isfinite(demand_nm):
            raise ValueError(f"DemandRule.step: non-finite demand {demand_nm!r}")
        braking = s_d < 0.0
        t_max = law.limits.torque_max_nm
        plain = demand_window(demand_nm, t_max, braking)
        law.command_window = demand_window(demand_nm, t_max, braking, cap_nm)
        demand_nm = plain[0] if braking else plain[1]
        self.capped = law.command_window != plain
        try:
            t_z = law.step(omega_rad_s, v_m_s, torque_nm, s_d, dt_s, accel_m_s2=accel_m_s2,
                           s_d_rate_1_s=s_d_rate_1_s)
        finally:
            law.command_window = None
        self.record(law, t_z, demand_nm)
        return t_z

    def record(self, law: SlipLaw, t_z: float, demand_nm: float) -> None:
        """After the law's step under the window: ``law_nm`` and the mode flag (``demand_nm``: the
        plain window's demand edge; ``capped`` set by the caller). The controller core calls it
        when it ran the law itself (``vehicle.control``)."""
        tracked = law.status in ("tracking", "saturated")
        if not tracked:
            self.law_nm = math.nan
        elif self.capped and law.window_bound:
            self.law_nm = math.nan  # below the cap: the law's own command is not known (mode kept)
        elif law.window_bound and demand_nm != 0.0 and abs(t_z) >= min(abs(demand_nm), law.limits.torque_max_nm):
            self.law_nm = math.copysign(math.inf, demand_nm)  # beyond the demand: the demand is applied
        else:
            self.law_nm = t_z  # the law's command (0 when it would reverse the torque)
        self.update_mode(demand_nm, self.law_nm)
