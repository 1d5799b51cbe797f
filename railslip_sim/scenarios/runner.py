# SPDX-License-Identifier: Apache-2.0
"""Offline closed loop: one plant and one law, no ROS, returning time traces.

Per control period k (period ``control_period_s``): measure the plant, call the law, hold the
command over the period (ZOH) while the plant integrates. Traces are sampled at the control
instants, before the step's command is applied; ``torque_command_nm[k]`` is the command held
over [t_k, t_k+1). The ``*_measured_*`` fields and ``s_d_rate_1_s`` are what the law (or the
estimator before it) was given: an offline bag carries those, so that a re-run of the bag feeds
every law exactly its inputs.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from railslip_control.laws.base import SlipLaw


@dataclass(frozen=True)
class SlipProfile:
    """s_d(t): piecewise linear through ``points`` ((t_s, s_d), ...), constant outside them."""

    points: tuple[tuple[float, float], ...] = ((0.0, 0.1),)

    def __post_init__(self) -> None:
        pts = tuple((float(t), float(s)) for t, s in self.points)
        if not pts:
            raise ValueError("SlipProfile needs at least one (t_s, s_d) point")
        if any(b[0] <= a[0] for a, b in zip(pts, pts[1:])):
            raise ValueError("SlipProfile times must increase strictly")
        if not all(math.isfinite(t) and math.isfinite(s) for t, s in pts):
            raise ValueError("SlipProfile points must be finite")
        object.__setattr__(self, "points", pts)

    @classmethod
    def constant(cls, s_d: float) -> "SlipProfile":
        return cls(((0.0, s_d),))

    def __call__(self, t_s: float) -> tuple[float, float]:
        """(s_d, ds_d/dt [1/s]) at t."""
        pts = self.points
        if t_s <= pts[0][0]:
            return pts[0][1], 0.0
        for (t0, s0), (t1, s1) in zip(pts, pts[1:]):
            if t_s < t1:
                rate = (s1 - s0) / (t1 - t0)
                return s0 + rate * (t_s - t0), rate
        return pts[-1][1], 0.0


@dataclass(frozen=True)
class Scenario:
    """The run: duration, control period, initial state and the slip reference."""

    duration_s: float = 5.0
    control_period_s: float = 1e-3
    v0_m_s: float = 10.0
    s0: float = 0.05
    slip_profile: SlipProfile = field(default_factory=SlipProfile)
    stop_below_m_s: float | None = None  # end the run when |v| falls below (braking to a stop)

    def __post_init__(self) -> None:
        if not (self.duration_s > 0.0 and self.control_period_s > 0.0):
            raise ValueError("Scenario.duration_s and control_period_s must be > 0")


def check_offline_values(values) -> None:
    """ValueError for controller values the single-axle offline runner would not run as the node does: the
    driver's demand (``demand.enabled``) is the controller core's window on the law (and the four-axle
    runner's demand rule); this loop runs the law alone, so such a run, a suite row or a sweep of
    ``demand.torque_nm`` would be the law's without the demand, silently."""
    if values.get("demand.enabled"):
        raise ValueError("demand.enabled is true: the single-axle offline runner does not apply the driver's demand "
                         "(the controller node does, and the four-axle runner); its run would be the law alone")


TRACE_FIELDS = (
    "t_s", "slip", "s_d", "velocity_m_s", "wheel_speed_rad_s", "torque_command_nm", "torque_nm",
    "t_nd_nm", "filter_state_nm", "adhesion_force_n", "available_force_n", "normal_force_n",
    "distance_m", "c_mu", "c_f1", "c_f2", "a_1", "a_2", "tracking",
    # what the sensors read and what the estimation stage handed the law
    "wheel_speed_measured_rad_s", "velocity_measured_m_s", "slip_measured",
    "accel_measured_m_s2", "torque_measured_nm", "s_d_rate_1_s",
    "wheel_speed_estimated_rad_s", "velocity_estimated_m_s", "slip_estimated", "slip_rate_estimated_1_s",
    # the re-adhesion supervisor: the reference the law tracked (s_d is the scenario's) and its state
    "reference_slip", "supervisor_state",
)


def loop_path(plant, law: SlipLaw, estimator=None, supervisor=None) -> str:
    """Which loop :func:`run_closed_loop` runs for these objects (with ``kernel=None``), in words:
    the compiled kernel, or the readable loop and why (for a run's output)."""
    from railslip_sim.scenarios import kernel as K

    why = K.coverage(plant, law, estimator, supervisor)
    return f"compiled closed-loop kernel ({K.compiled.REASON})" if why is None else f"readable loop: {why}"


def run_closed_loop(plant, law: SlipLaw, scenario: Scenario,
                    progress: Callable[[float], None] | None = None, estimator=None,
                    supervisor=None, kernel: bool | None = None) -> dict[str, np.ndarray]:
    """Run ``law`` against ``plant`` (already reset) for the scenario; return the traces.

    ``plant`` offers ``measure()``, ``truth()`` and ``step(T_z, dt_s)``; ``law`` offers
    ``step(...)`` of :class:`~railslip_control.laws.base.SlipLaw`. ``estimator`` (an
    :class:`~railslip_control.estimation.kalman.AxleEstimator`, from ``make_estimator``) stands
    between the readings and the law as in ControllerCore; None hands the readings on.
    ``supervisor`` (a :class:`~railslip_control.supervision.readhesion.ReadhesionSupervisor`, from
    ``make_supervisor``) shapes s_d from the estimated slip and slip rate, as in ControllerCore; it
    needs the estimator (the pass-through one will do).
    ``progress``, if given, is called with the fraction done about every 5 %.

    ``kernel``: None runs the compiled closed-loop kernel (:mod:`railslip_sim.scenarios.kernel`,
    the same arithmetic as this loop) when it covers the objects and numba is enabled, else this
    loop; False always this loop; True the kernel or a ValueError saying why not. The traces and
    the objects' final state are the same either way (tests/unit/test_kernel.py).
    """
    dt = scenario.control_period_s
    n = int(round(scenario.duration_s / dt))
    # one preallocated block, a row per trace (contiguous), a column per control step: one write a step
    block = np.empty((len(TRACE_FIELDS), n))  # every step writes its whole column; the rest is cut off
    nan = math.nan
    uses_accel = law.uses_acceleration
    wheel_radius_m = law.model.wheel_radius_m  # the controller's R, to show the slip it would see
    if supervisor is not None and estimator is None:
        raise ValueError("run_closed_loop: a supervisor needs an estimator (make_estimator gives a pass-through)")
    if kernel is not False:
        from railslip_sim.scenarios import kernel as K

        why = K.coverage(plant, law, estimator, supervisor)
        if why is None:
            k = K.run_kernel(plant, law, scenario, block, estimator, supervisor, progress)
            return {name: block[i, :k] for i, name in enumerate(TRACE_FIELDS)}
        if kernel:
            raise ValueError(f"run_closed_loop(kernel=True): the kernel does not cover this run: {why}")
    report_every = max(1, n // 20)
    stop_below = scenario.stop_below_m_s
    slip_profile = scenario.slip_profile
    measure, truth_now, plant_step, law_step = plant.measure, plant.truth, plant.step, law.step
    k = 0
    for k in range(n):
        meas = measure()
        truth = truth_now()
        if stop_below is not None and abs(truth.velocity_m_s) < stop_below:
            break
        s_d, s_d_rate = slip_profile(meas.t_s)
        omega_m, v_m, accel_m, torque_m = meas.wheel_speed_rad_s, meas.velocity_m_s, meas.accel_m_s2, meas.torque_nm
        if estimator is not None:
            omega, v, accel = estimator.step(omega_m, v_m, accel_m, torque_m, dt)
            estimated = (omega, v, estimator.slip, estimator.slip_rate_1_s)
        else:
            omega, v, accel = omega_m, v_m, accel_m if uses_accel else 0.0
            estimated = (nan, nan, nan, nan)
        s_ref, s_ref_rate = s_d, s_d_rate
        supervisor_state = nan
        if supervisor is not None:
            s_ref, s_ref_rate = supervisor.step(estimator.slip, estimator.slip_rate_1_s, s_d, s_d_rate, dt,
                                                omega_rad_s=omega, torque_nm=torque_m)  # peak seeker's inputs
            supervisor_state = supervisor.state_code
        law.safety_wheel_speed_rad_s = omega_m  # the braking safety watches the reading, not the estimate
        t_z = law_step(omega, v, torque_m, s_ref, dt, accel_m_s2=accel, s_d_rate_1_s=s_ref_rate)
        filter_state, c_mu, c_f1, c_f2, a_1, a_2 = law.adaptive_state()
        slip_measured = (omega_m * wheel_radius_m - v_m) / v_m if v_m != 0.0 else nan
        block[:, k] = (  # in TRACE_FIELDS order
            truth.t_s, truth.slip, s_d, truth.velocity_m_s, truth.wheel_speed_rad_s, t_z, truth.torque_nm,
            law.t_nd, filter_state, truth.adhesion_force_n, truth.available_force_n, truth.normal_force_n,
            truth.distance_m, c_mu, c_f1, c_f2, a_1, a_2,
            1.0 if law.status in ("tracking", "saturated") else 0.0,
            omega_m, v_m, slip_measured, accel_m, torque_m, s_d_rate, *estimated, s_ref, supervisor_state)
        plant_step(t_z, dt)
        if progress is not None and k % report_every == 0:
            progress(k / n)
    else:
        k = n
    if progress is not None:
        progress(1.0)
    return {name: block[i, :k] for i, name in enumerate(TRACE_FIELDS)}


_REUSED = threading.local()  # run_closed_loops(reuse=True)'s block, one per thread (a Dask worker may run
# several tasks at once in threads)


def run_closed_loops(runs, scenarios, wall_s: list | None = None, reuse: bool = False, fields=None,
                     batches: list | None = None) -> list:
    """:func:`run_closed_loop` for each ``(plant, law, estimator, supervisor)`` of ``runs`` (plants
    reset) with its scenario (``scenarios[i]``). Runs that share a structure
    (:func:`railslip_sim.scenarios.kernel.batch_key`: one law and plant family, same timing and
    reference; parameters, gains and seeds may differ), at least ``kernel.BATCH_MIN`` of them, run in
    lock step in one compiled call (:func:`~railslip_sim.scenarios.kernel.run_kernel_batch`); the
    others one by one as ``run_closed_loop`` runs them (the one-case kernel or the readable loop).
    Beyond the paper: speed only. Per run, in order: its traces (the same values and final object
    state as ``run_closed_loop`` gives it alone, whatever else is in the batch:
    tests/unit/test_kernel_batch.py; a batch's traces are views into one block per batch) or the
    exception it raised. ``wall_s``, if given, is filled with each run's share of the wall time.
    ``reuse``: the batches' blocks are parts of one block held from the last such call in this thread,
    when it is large enough (a new one costs ~0.4 ms of page faults a 5 s case), a separate part for
    each batch of the call: the traces are then valid only until the next such call in the same thread.
    ``fields``: the trace fields a batch keeps (names of TRACE_FIELDS; torque_command_nm is always kept),
    to spare the others' memory traffic when only some are read (the sweep's judgement:
    0.38 -> 0.34 us a case and period with one field's traffic instead of 31, A/B); a run outside a batch
    returns all of them. ``batches``, if given, is filled with one ``(members, block, names, steps)`` per
    lock-step batch: the runs' indices, the block (members x steps x fields ``names``) their traces are
    views of, and each member's steps run (0 for a member that raised), for judging them together."""
    import time

    from railslip_sim.scenarios import kernel as K

    runs = list(runs)
    columns = None if fields is None else sorted({TRACE_FIELDS.index(f) for f in (*fields, "torque_command_nm")})
    names = TRACE_FIELDS if columns is None else tuple(TRACE_FIELDS[j] for j in columns)
    out: list = [None] * len(runs)
    shares = [0.0] * len(runs)
    groups: dict = {}
    for i, ((plant, law, est, sup), scenario) in enumerate(zip(runs, scenarios)):
        key = K.batch_key(plant, law, scenario, est, sup) if K.compiled.enabled() else None
        groups.setdefault(("one", i) if key is None else key, []).append(i)
    def batched(key, members):
        return key[0] != "one" and len(members) >= K.BATCH_MIN

    def shape_of(members):
        scenario = scenarios[members[0]]
        return len(members), int(round(scenario.duration_s / scenario.control_period_s)), len(names)

    if reuse:  # one held block for the whole call, each batch its own part of it: every batch's traces stay
        # valid until the next call (before 92a0773 each batch started at the block's start, so a later batch of k
        # cases overwrote the first k cases' traces of an earlier one: any task of two or more batches, i.e. of
        # cases that differ in law or in anything batch_key holds, judged those cases on another batch's traces)
        need = sum(math.prod(shape_of(m)) for key, m in groups.items() if batched(key, m))
        held = getattr(_REUSED, "block", None)
        if need and (held is None or held.size < need):
            held = _REUSED.block = np.empty(need)
        offset = 0
    for key, members in groups.items():
        started = time.perf_counter()
        if batched(key, members):
            scenario = scenarios[members[0]]  # the batch's (one batch_key: one timing, reference and stop)
            shape = shape_of(members)
            if not reuse:
                blocks = np.empty(shape)
            else:
                size = math.prod(shape)
                blocks = held[offset:offset + size].reshape(shape)
                offset += size
            try:
                done = K.run_kernel_batch([runs[i] for i in members], scenario, blocks, columns)
            except Exception as exc:  # noqa: BLE001 - every run of the batch reports it, none is dropped
                done = [(0, exc)] * len(members)
            steps = [0] * len(members)
            for c, (i, (k, err)) in enumerate(zip(members, done)):
                if isinstance(err, BaseException):
                    out[i] = err
                elif err:
                    out[i] = ValueError(err)
                else:
                    out[i] = {name: blocks[c, :k, j] for j, name in enumerate(names)}
                    steps[c] = k
            if batches is not None:
                batches.append((list(members), blocks, names, steps))
        else:
            for i in members:
                plant, law, est, sup = runs[i]
                try:
                    out[i] = run_closed_loop(plant, law, scenarios[i], estimator=est, supervisor=sup)
                except Exception as exc:  # noqa: BLE001 - returned with its run
                    out[i] = exc
        share = (time.perf_counter() - started) / len(members)
        for i in members:
            shares[i] = share
    if wall_s is not None:
        wall_s[:] = shares
    return out
