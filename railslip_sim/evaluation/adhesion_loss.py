# SPDX-License-Identifier: Apache-2.0
"""Figures of adhesion loss and recovery (issue 14), from ground-truth traces.

All take the traces of :func:`~railslip_sim.scenarios.runner.run_closed_loop` (true slip) and a
window [t0, t1) in seconds:

- :func:`peak_slip`: max |s| in the window;
- :func:`settling_time`: the first time after t0 from which |s - s_d| < band holds for ``hold_s``,
  minus t0 (inf if never);
- :func:`saturated_fraction`: the fraction of samples with |T_z| at the torque limit;
- :func:`window_utilisation`: sign(s_d) sum F_a / sum mu_max,true N in the window;
- :func:`reverse_rotation`: min of omega v / |v| [rad/s]: < 0 means the wheel turned against the
  direction of travel at some instant.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from dataclasses import asdict, dataclass

import numpy as np

SETTLE_BAND = 0.02
SETTLE_HOLD_S = 0.2


def _mask(traces, t0: float, t1: float = np.inf) -> np.ndarray:
    t = np.asarray(traces["t_s"])
    mask = (t >= t0) & (t < t1)
    if not mask.any():
        raise ValueError(f"no samples in [{t0}, {t1}) s")
    return mask


def peak_slip(traces, t0: float = 0.0, t1: float = np.inf) -> float:
    return float(np.max(np.abs(np.asarray(traces["slip"])[_mask(traces, t0, t1)])))


def settling_time(traces, t0: float, band: float = SETTLE_BAND, hold_s: float = SETTLE_HOLD_S,
                  reference: str = "s_d") -> float:
    """Seconds after t0 until |s - reference| < band holds for hold_s (inf if it never does).
    Against ``reference_slip`` a sample in which the supervisor is still recovering (state 2)
    does not count as settled: its glide reference follows the slip down, so being near it does
    not mean the wheel is back."""
    t = np.asarray(traces["t_s"])
    inside = np.abs(np.asarray(traces["slip"]) - np.asarray(traces[reference])) < band
    if reference == "reference_slip" and "supervisor_state" in traces:
        inside &= np.asarray(traces["supervisor_state"]) != 2.0
    start = None
    for k in np.flatnonzero(t >= t0):
        if inside[k]:
            if start is None:
                start = t[k]
            if t[k] - start >= hold_s - 1e-12:
                return float(start - t0)
        else:
            start = None
    return float("inf")


def saturated_fraction(traces, torque_max_nm: float, t0: float = 0.0, t1: float = np.inf) -> float:
    cmd = np.abs(np.asarray(traces["torque_command_nm"])[_mask(traces, t0, t1)])
    return float(np.mean(cmd >= torque_max_nm * (1.0 - 1e-9)))


def window_utilisation(traces, t0: float = 0.0, t1: float = np.inf) -> float:
    m = _mask(traces, t0, t1)
    used = np.sum(np.sign(np.asarray(traces["s_d"])[m]) * np.asarray(traces["adhesion_force_n"])[m])
    return float(used / np.sum(np.asarray(traces["available_force_n"])[m]))


def reverse_rotation(traces) -> float:
    """min over the run of omega sign(v) [rad/s] (>= 0: the wheel never turned backwards)."""
    omega = np.asarray(traces["wheel_speed_rad_s"])
    v = np.asarray(traces["velocity_m_s"])
    return float(np.min(omega * np.sign(v)))


@dataclass(frozen=True)
class DropFigures:
    """The issue's figures for one run with an adhesion drop at ``drop_s`` (window: 1 s)."""

    peak_slip: float
    settling_s: float
    saturated_drop_second: float
    utilisation_drop_second: float
    utilisation_run: float

    def as_dict(self) -> dict:
        return asdict(self)


def drop_figures(traces, drop_s: float, torque_max_nm: float, transient_s: float = 0.5) -> DropFigures:
    t1 = drop_s + 1.0
    return DropFigures(
        peak_slip=peak_slip(traces, drop_s, t1),
        settling_s=settling_time(traces, drop_s),
        saturated_drop_second=saturated_fraction(traces, torque_max_nm, drop_s, t1),
        utilisation_drop_second=window_utilisation(traces, drop_s, t1),
        utilisation_run=window_utilisation(traces, transient_s),
    )


# -- non-realisable references and the report (python -m railslip_sim.evaluation.adhesion_loss) --------
class _Scheduled:
    """A law that is told the plant's truth (non-realisable): at every rail change it is retuned
    to the exact plant model of the new rail (curve, friction, resistance, tau, gamma); with
    ``bang_bang`` it commands -sign(s_d) T_max from the first period on a worse rail until the
    slip has risen past s_d and is back at it: the lowest peak slip any drive with this torque
    limit and lag can reach (the bound row). The rail is read at the plant's own clock
    (``plant.t_s``, as the plant takes it for the period), so the cut starts in the first period
    on the new rail, not one before it (k dt is 2.5 where the plant's summed clock is still
    2.4999999999998 and keeps the old rail for that period). With ``delay_periods`` 1 (the causal
    bound row) it learns of the rail one period late: the cut starts in the first period after the
    one in which the rail changed, the first sample whose measurement shows the change, which is
    the earliest any controller can cut."""

    def __init__(self, law, plant, dt_s: float, bang_bang: bool, delay_periods: int = 0) -> None:
        self.law, self.plant, self.p, self.dt_s, self.bang_bang = law, plant, plant.params, dt_s, bang_bang
        self.delay_periods = delay_periods
        self._curve = plant.params.curve_at(0.0)
        self._banging = False
        self._seen: list = []  # the rail of the last delay_periods periods, oldest first
        self._retune(self._curve)

    def __getattr__(self, name):
        return getattr(self.law, name)

    def _retune(self, curve) -> None:
        law = self.law
        model = dataclasses.replace(law.model, adhesion=curve, friction_coeff_nm_s_rad=24.0,
                                    resistance_linear_n_s_m=180.0, resistance_quadratic_n_s2_m2=7.2)
        gains = dataclasses.replace(law.gains, tau0_s=self.p.torque_lag_s or law.gains.tau0_s,
                                    gamma0=self.p.torque_gain)
        law.retune(model, gains, law.limits)

    def step(self, omega_rad_s, v_m_s, torque_nm, s_d, dt_s, accel_m_s2=0.0, s_d_rate_1_s=0.0):
        curve = self.p.curve_at(self.plant.t_s)
        if self.delay_periods:  # the causal bound: it learns of the rail delay_periods periods late
            self._seen.append(curve)
            curve = self._seen.pop(0) if len(self._seen) > self.delay_periods else self._curve
        if curve != self._curve:
            if self.bang_bang and curve.mu_max < self._curve.mu_max:
                self._banging, self._past = True, False
            self._curve = curve
            self._retune(curve)
        if self._banging:  # until the slip has risen past s_d and come back to it
            sign = 1.0 if s_d >= 0.0 else -1.0
            s = (omega_rad_s * self.law.model.wheel_radius_m - v_m_s) / v_m_s
            self._past = self._past or sign * s > abs(s_d) + 0.02
            if not (self._past and sign * s <= abs(s_d)):
                self.law._in_band = False  # restart the law's filters at the end of the bang
                self.law.command_nm = self.law.output_nm = -sign * self.law.limits.torque_max_nm
                return self.law.output_nm
            self._banging = False
        return self.law.step(omega_rad_s, v_m_s, torque_nm, s_d, dt_s, accel_m_s2, s_d_rate_1_s)


class _OracleReference:
    """The reference half of the exact-model oracle (non-realisable): it hands the law the slip at
    the true maximum of the rail's curve now, sign(s_d) s*(v, t) (:meth:`EP07BogieParams.peak`:
    s_max of (59), or the moving peak of the polach_type curve), read from the plant. Stands where
    the supervisor stands in :func:`run_closed_loop`, so the traces' ``reference_slip`` is it."""

    state_code = math.nan

    def __init__(self, plant) -> None:
        self.plant = plant
        self._last = math.nan

    def step(self, s, s_rate_1_s, s_d, s_d_rate_1_s, dt_s, omega_rad_s=math.nan, torque_nm=math.nan):
        p = self.plant.params
        sign = 1.0 if s_d >= 0.0 else -1.0
        ref = sign * p.peak(p.curve_at(self.plant.t_s), self.plant.x[1])[0]
        rate = 0.0 if not math.isfinite(self._last) else (ref - self._last) / dt_s
        self._last = ref
        return ref, (rate if abs(rate) < 1.0 else 0.0)  # a rail change is a step, not a rate


class _ExactModelOracle:
    """The law half of the exact-model oracle (non-realisable): it reads the plant's true state
    (omega, v, T_N), its rail curve, N(t), T_f, F_f, tau and gamma, and linearises the slip
    dynamics exactly (from (1), (2), (4))::

        ds/dt = a(x) + b T_N,   b = R/(J v),
        a(x)  = -(R/(J v)) (R F_a + T_f) - (1 + s)(F_a - F_f)/(M v)
        T_N*  = (ds_ref/dt - a(x) - k_s (s - s_ref)) / b            clipped to +-gamma T_max
        T_z   = (T_N + tau (dT_N*/dt - k_T (T_N - T_N*))) / gamma   clipped to +-T_max (lag (5))

    with dT_N*/dt the backward difference over the period (a rail change is a step of T_N*, so the
    first period on a worse rail commands the full cut, as the bang-bang bound does). Gains scale
    with the drive's lag, k_s = 12/tau, k_T = 6/tau [1/s] (40 and 20 for tau = 0.3 s: the best of a
    small grid on the four tau = 0.3 s drops; on the tau = 0.05 s drops 240 and 120 are as good as
    any of that grid, docs/adhesion_loss.md). Outside 0.5 m/s < |v| it commands 0. It offers what
    :func:`run_closed_loop` reads of a law."""

    uses_acceleration = False

    def __init__(self, plant, model, torque_max_nm: float, k_s: float | None = None,
                 k_t: float | None = None) -> None:
        self.plant, self.model, self.torque_max_nm = plant, model, torque_max_nm
        tau = max(plant.params.torque_lag_s, 0.01)
        self.k_s = 12.0 / tau if k_s is None else k_s
        self.k_t = 6.0 / tau if k_t is None else k_t
        self.t_nd = math.nan
        self.status = "tracking"
        self._t_nd_prev = math.nan

    def adaptive_state(self):
        return (math.nan,) * 6

    def step(self, omega_rad_s, v_m_s, torque_nm, s_d, dt_s, accel_m_s2=0.0, s_d_rate_1_s=0.0):
        plant = self.plant
        p = plant.params
        omega, v, t_n = plant.x[0], plant.x[1], plant.x[2]
        if abs(v) <= 0.5:
            self._t_nd_prev, self.status = math.nan, "below_band"
            return 0.0
        r, j, m = p.wheel_radius_m, p.wheel_inertia_kg_m2, p.mass_kg
        s = (omega * r - v) / v
        f_a = p.mu(p.curve_at(plant.t_s), s, v) * p.normal_force(plant.t_s)
        b = r / (j * v)
        a = -b * (r * f_a + p.friction(omega)) - (1.0 + s) * (f_a - p.resistance(v)) / (m * v)
        limit = self.torque_max_nm
        t_nd = (s_d_rate_1_s - a - self.k_s * (s - s_d)) / b
        t_nd = max(-p.torque_gain * limit, min(p.torque_gain * limit, t_nd))
        rate = 0.0 if not math.isfinite(self._t_nd_prev) else (t_nd - self._t_nd_prev) / dt_s
        self._t_nd_prev = self.t_nd = t_nd
        t_z = (t_n + p.torque_lag_s * (rate - self.k_t * (t_n - t_nd))) / p.torque_gain
        clipped = max(-limit, min(limit, t_z))
        self.status = "saturated" if clipped != t_z else "tracking"
        return clipped


REFERENCES = ("bang_bang_bound", "causal_bang_bang_bound", "exact_model_oracle")
REPORT_LAWS = ("theorem3", "theorem6", "theorem3_cfb", "theorem6_cfb", "theorem3_cfb+peak_seeking")


def run_row(name: str, scenario, config_dir):
    """Traces of one law (``config/ep07_<name>.yaml``, ``config/fast_drive/`` for the ``*_fast_drive``
    scenarios; with its estimator and supervisor) or of a
    reference (``REFERENCES``: the bang-bang bound and the causal bang-bang bound (its cut one
    period later, in the first sample whose measurement shows the rail change), after the cut the saturation-aware Theorem 3
    told the exact plant, supervisor off; the exact-model oracle, :class:`_ExactModelOracle`
    tracking :class:`_OracleReference`) on one scenario file."""
    from railslip_control.runtime.parameters import load_params_file, make_estimator, make_law, make_supervisor
    from railslip_sim.scenarios.loader import load_scenario
    from railslip_sim.scenarios.runner import run_closed_loop

    cfg = load_scenario(scenario)
    if Path(scenario).stem.endswith("_fast_drive") and (config_dir / "fast_drive").is_dir():
        config_dir = config_dir / "fast_drive"  # the drive-matched gains (tau_0 = 0.033 s)
    if name == "exact_model_oracle":
        values = load_params_file(config_dir / "ep07_theorem3_cfb.yaml")
        plant = cfg.make_plant()
        law = make_law(values)
        oracle = _ExactModelOracle(plant, law.model, law.limits.torque_max_nm)
        return run_closed_loop(plant, oracle, cfg.scenario, estimator=make_estimator(values),
                               supervisor=_OracleReference(plant)), cfg
    if name in REFERENCES:
        values = {**load_params_file(config_dir / "ep07_theorem3_cfb.yaml"), "supervisor.enabled": False}
        plant = cfg.make_plant()
        law = _Scheduled(make_law(values), plant, cfg.scenario.control_period_s, name != "exact_model_oracle",
                         delay_periods=1 if name == "causal_bang_bang_bound" else 0)
    else:
        law_name, _, mode = name.partition("+")  # "<law>+peak_seeking": s_d_mode peak_seeking
        values = load_params_file(config_dir / f"ep07_{law_name}.yaml")
        if mode:
            values["s_d_mode"] = mode
        law = make_law(values)
        plant = cfg.make_plant()
    return run_closed_loop(plant, law, cfg.scenario, estimator=make_estimator(values),
                           supervisor=None if name in REFERENCES else make_supervisor(values)), cfg


def report(scenario_names=None, rows=REPORT_LAWS + REFERENCES) -> list[dict]:
    """The issue's figures for every row on every adhesion-loss scenario (config/adhesion_loss)."""
    from railslip_control.paths import config_dir

    cfg_dir = config_dir()
    paths = sorted((cfg_dir / "adhesion_loss").glob("*.yaml"))
    out = []
    for path in paths:
        if scenario_names and path.stem not in scenario_names:
            continue
        for name in rows:
            traces, cfg = run_row(name, path, cfg_dir)
            drop_s = cfg.plant.rail_changes[0].t_s if cfg.plant.rail_changes else 0.0
            row = {"scenario": path.stem, "row": name, "peak_slip": peak_slip(traces, drop_s),
                   "settling_s": settling_time(traces, drop_s),
                   "settling_reference_s": settling_time(traces, drop_s, reference="reference_slip"),
                   "utilisation_run": window_utilisation(traces, 0.5)}
            if cfg.plant.rail_changes:
                row.update(saturated_drop_second=saturated_fraction(traces, 80_000.0, drop_s, drop_s + 1.0),
                           utilisation_drop_second=window_utilisation(traces, drop_s, drop_s + 1.0))
                end = float(traces["t_s"][-1])
                if end >= drop_s + 2.0 and len(cfg.plant.rail_changes) == 1:  # the peak moved and stays
                    row["utilisation_2s_after"] = window_utilisation(traces, drop_s + 2.0)
            if cfg.scenario.stop_below_m_s is not None:
                row.update(min_omega_sign_v=reverse_rotation(traces), **_braking(traces, cfg))
            out.append(row)
    return out


def _braking(traces, cfg, handover_m_s: float = 2.5) -> dict:
    from railslip_sim.evaluation.suite import ideal_stopping_distance

    v = np.asarray(traces["velocity_m_s"])
    k = int(np.argmax(v < handover_m_s))
    d_ideal = ideal_stopping_distance(cfg.plant, cfg.scenario.v0_m_s, handover_m_s)
    return {"extension_to_handover": float(traces["distance_m"][k] / d_ideal - 1.0) if k else math.inf,
            "lowest_slip_above_handover": float(np.min(np.asarray(traces["slip"])[v > handover_m_s]))}


def markdown(rows: list[dict]) -> str:
    keys = ("peak_slip", "settling_s", "settling_reference_s", "saturated_drop_second", "utilisation_drop_second",
            "utilisation_run", "utilisation_2s_after", "min_omega_sign_v", "extension_to_handover", "lowest_slip_above_handover")
    lines = ["| scenario | row | " + " | ".join(keys) + " |", "|---" * (len(keys) + 2) + "|"]
    for r in rows:
        lines.append(f"| {r['scenario']} | {r['row']} | " + " | ".join(
            "-" if k not in r else ("inf" if math.isinf(r[k]) else f"{r[k]:.3f}") for k in keys) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    import argparse
    import json

    parser = argparse.ArgumentParser(description="Adhesion loss and recovery: the issue-14 figures.")
    parser.add_argument("--scenarios", nargs="*")
    parser.add_argument("--rows", nargs="*", default=list(REPORT_LAWS + REFERENCES))
    parser.add_argument("--json", type=str)
    args = parser.parse_args(argv)
    rows = report(args.scenarios, tuple(args.rows))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
