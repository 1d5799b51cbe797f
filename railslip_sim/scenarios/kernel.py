# SPDX-License-Identifier: Apache-2.0
"""The offline closed loop of :func:`railslip_sim.scenarios.runner.run_closed_loop` compiled
(numba, nopython): sensors, estimation stage, law, ground truth, trace write and the plant's RK4
sub-steps of every control period in one compiled loop. Beyond the paper: speed only.

The readable code is the reference, and this module repeats its arithmetic in the same order
(no ``fastmath``, so IEEE operations as CPython does them):

- the EP07 plant: :func:`railslip_sim.plants.compiled.ep07_rk4` (itself ``ep07_rhs`` + ``rk4``),
  ``EP07Bogie.measure``/``truth``/``before_step``/``step``, rail changes, Curtius-Kniffler; and the
  PMSM rig (``rig_rk4``, ``PMSMRig.measure``/``truth``: encoder quantum, current noise);
- the sensors: :class:`railslip_sim.plants.sensors.SensorChain` (every stage: white and
  band-limited noise, encoder, quantum, delay, outliers, acceleration noise), drawing from the
  plant's own ``numpy.random.Generator`` objects (numba draws the same numbers from them and
  advances their state, so the noise is the readable run's, draw for draw);
- the estimation stage: :class:`railslip_control.estimation.kalman.AxleEstimator` (Kalman and
  pass-through);
- the laws: the template :meth:`railslip_control.laws.base.SlipLaw.step` (guard, ramp, clip,
  braking taper and lock protection, restart) with the slip and slip-velocity outer loops
  (:mod:`~railslip_control.laws.outer_loops`, eqs. (13), (16), (22), (48), (49)), the four torque
  loops (:mod:`~railslip_control.laws.torque_loops`: T_N input, (20)/(51), (27)-(32)/(53)-(54),
  (34)-(39)/(55)-(56)) and the adaptive laws (23), (32), (39), (52), (54), (56): Theorems 1-6 and
  the two torque-input variants; and the PI baseline (:mod:`~railslip_control.laws.pi_slip`);
- a re-adhesion supervisor only when it is disabled without a peak seeker (it then hands s_d on).

:func:`coverage` says whether a run is covered (exact classes, eq. (59) curves, look-up tables);
the runner uses the kernel then and the readable loop otherwise (``run_closed_loop(kernel=...)``,
``RAILSLIP_COMPILED=0`` switches it off with the compiled plants). After a kernel run the plant,
the sensors, the estimator and the law hold the state the readable loop would leave them in.
Tested against the readable loop: tests/unit/test_kernel.py (slip and torque traces to 1e-9).

:func:`closed_loop_batch` (through :func:`run_kernel_batch`, used by
``runner.run_closed_loops`` and the sweep) runs B EP07 cases of one structure (:func:`batch_key`)
in lock step in one call: the plant's RK4 sub-steps vectorised across the cases, and so are the
Kalman stage and the adaptive laws on their regular path (a case off it runs this module's scalar
functions that period), the sensors and trace write per case, the sensor noise from pre-drawn streams of the plants'
own generators (the same numbers in the same order; the generators are left where the one-case
kernel leaves them). Each case's traces and final state are the one-case kernel's bit for bit,
whatever else is in the batch (tests/unit/test_kernel_batch.py).
"""

from __future__ import annotations

import math

import numpy as np

from railslip_sim.plants import compiled

__all__ = ["batch_key", "coverage", "run_kernel", "run_kernel_batch"]

if compiled.AVAILABLE:
    import hashlib
    import os
    from pathlib import Path

    import numba

    _njit = numba.njit(cache=True, nogil=True)
    # small functions on every step's path inlined by numba itself (a call between compiled functions
    # costs ~10-30 ns here); the large ones stay calls, so that the compile time stays short
    _njit_inline = numba.njit(cache=True, nogil=True, inline="always")
    # numba's cache checks only the cached function's own file; the kernel inlines the plant's compiled
    # functions, so its cache lives in a folder named after both sources (a change to either recompiles)
    _STAMP = hashlib.sha1(b"".join(Path(f).read_bytes() for f in (__file__, compiled.__file__))).hexdigest()[:16]
    _CACHE_DIR = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = os.path.join(_CACHE_DIR, f"kernel_{_STAMP}") if _CACHE_DIR else _CACHE_DIR
else:  # pragma: no cover - without numba nothing here is called (coverage says no)
    def _njit(func):
        return func

    _njit_inline = _njit

from railslip_sim.plants.compiled import (  # noqa: E402
    E_CK, E_FDX, E_FN, E_GAIN, E_J, E_KAPPA, E_LAG, E_M, E_MU, E_N0, E_OSC, E_R, E_RDX, E_SMAX, E_SREG,
    _CK_AT_REST, _ep07_rhs, _mu59, _rig_rhs, ep07_rk4_into, rig_rk4_into)
from railslip_sim.plants.compiled import (  # noqa: E402
    P_FN as RP_FN, P_KAPPA as RP_KAPPA, P_LD as RP_LD, P_LQ as RP_LQ, P_MU as RP_MU, P_N as RP_N, P_OSC as RP_OSC,
    P_PP as RP_PP, P_PSI as RP_PSI, P_R1 as RP_R1, P_R2 as RP_R2, P_SMAX as RP_SMAX, P_SREG as RP_SREG)

STATUS = ("tracking", "saturated", "below_band", "above_band", "invalid_input")
_TRACK, _SAT, _BELOW, _ABOVE, _INVALID = 0.0, 1.0, 2.0, 3.0, 4.0

# law parameters (lp)
(L_R, L_J, L_M, L_N0, L_MU, L_SMAX, L_KAPPA, L_BT, L_AF, L_BF, L_CF, L_K, L_KT, L_KFT, L_G0, L_G1, L_G2, L_U0, L_U1,
 L_SIGMA, L_BETA, L_BD, L_TSCALE, L_VREF, L_VFHZ, L_TAU0, L_GAMMA0, L_P1, L_P2, L_TMAX, L_VMIN, L_VMAX, L_GUARD,
 L_RAMP, L_HANDOVER, L_HOLD, L_LOCK, L_KP, L_KI, L_FF, L_DLAG, L_LOCKRHO, L_ENV, L_COUNT) = range(44)
# law state (ls)
(S_CMD, S_STATUS, S_S, S_SD, S_ERR, S_TND, S_TERR, S_INBAND, S_HANDOVER, S_LOCK, S_DIR, S_OPREV, S_ORATE, S_DT, S_TQ,
 S_TH0, S_TH1, S_TH2, S_A0, S_A1, S_XI0, S_XI1, S_XI2, S_VF, S_Y, S_RESTARTS, S_INT, S_PIE, S_OUT, S_COUNT) = range(30)
# estimator parameters (ep) and state (es)
(Q_R, Q_J, Q_M, Q_BT, Q_AF, Q_BF, Q_CF, Q_RW, Q_RV, Q_RA, Q_TN, Q_FD, Q_VD, Q_DELAY, Q_GATE, Q_PRIOR, Q_VMIN, Q_VMAX,
 Q_COUNT) = range(19)
(X_RUN, X_STATUS, X_OMEGA, X_V, X_ACC, X_SLIP, X_SRATE, X_FOUT, X_TPREV, X_REJ0, X_REJ1, X_REJ2, X_W, X_VV, X_F,
 X_P11, X_P12, X_P13, X_P22, X_P23, X_P33, X_RESETS, X_REJECTED, X_COUNT) = range(24)
# sensor parameters (sp) and state (ss)
(N_WABS, N_WREL, N_WBAND, N_PPR, N_QUANT, N_VABS, N_VREL, N_VBAND, N_DELAY, N_OUTP, N_OUTR, N_ACC, N_COUNT) = range(13)
# C_NI, C_UI: the next index into a batch case's pre-drawn normal and uniform streams (closed_loop_batch)
(C_LAST_T, C_WN, C_VN, C_ANGLE, C_LAST_W, C_LAST_COUNT, C_HEAD, C_TAIL, C_NI, C_UI, C_COUNT) = range(11)
# plant state (ps): x[0..3], t, command, index of the curve in use (-1: the base curve)
P_T, P_CMD, P_CURVE = 4, 5, 6


@_njit_inline
def _res0(c, a, b, v):
    """NominalModel.resistance_force0 with c = c_F0, a = a_F0, b = b_F0."""
    drag = v * (a + b * abs(v))
    if c != 0.0 and v != 0.0:
        drag += math.copysign(c, v)
    return drag


# -- sensors --------------------------------------------------------------------------------------
def _std_normal(src, ss):
    """``src.standard_normal()`` from the plant's Generator (the one-case kernel), or the next number of a
    pre-drawn stream of them, ``ss[C_NI]`` its index (closed_loop_batch: numpy draws the same numbers in
    the same order either way)."""
    if isinstance(src, np.random.Generator):
        return src.standard_normal()
    i = int(ss[C_NI])
    ss[C_NI] = i + 1
    return src[i]


def _uniform(src, ss):
    """``src.random()``, or the next number of a pre-drawn stream (``ss[C_UI]`` its index)."""
    if isinstance(src, np.random.Generator):
        return src.random()
    i = int(ss[C_UI])
    ss[C_UI] = i + 1
    return src[i]


if compiled.AVAILABLE:
    from numba.core import types as _types
    from numba.extending import overload as _overload

    @_overload(_std_normal, inline="always")
    def _std_normal_compiled(src, ss):
        if isinstance(src, _types.NumPyRandomGeneratorType):
            return lambda src, ss: src.standard_normal()

        def stream(src, ss):
            i = int(ss[C_NI])
            ss[C_NI] = i + 1
            return src[i]
        return stream

    @_overload(_uniform, inline="always")
    def _uniform_compiled(src, ss):
        if isinstance(src, _types.NumPyRandomGeneratorType):
            return lambda src, ss: src.random()

        def stream(src, ss):
            i = int(ss[C_UI])
            ss[C_UI] = i + 1
            return src[i]
        return stream


@_njit
def _coloured(rng, ss, corner_hz, n, dt_s):
    """_Coloured.draw: (draw, new state)."""
    w = _std_normal(rng, ss)
    if corner_hz <= 0.0:
        return w, n
    if not math.isfinite(n) or dt_s <= 0.0:
        n = w
    else:
        a = math.exp(-2.0 * math.pi * corner_hz * dt_s)
        n = a * n + math.sqrt(1.0 - a * a) * w
    return n, n


@_njit
def _outlier(rng2, ss, p, rel, x):
    if _uniform(rng2, ss) < p:
        return x * (1.0 + (rel if _uniform(rng2, ss) < 0.5 else -rel))
    return x


@_njit_inline
def _floor(x):
    """sensors._floor as a float: math.floor below 2**52, x itself beyond and when NaN or infinite (int() of
    those, or beyond int64, is undefined in compiled code)."""
    return float(math.floor(x)) if abs(x) < 4503599627370496.0 else x


@_njit_inline
def _round(x):
    """sensors._round as a float (as _floor)."""
    return float(round(x)) if abs(x) < 4503599627370496.0 else x


@_njit
def _measure(rng, rng2, sp, ss, dl_t, dl_v, t_s, omega, v, accel):
    """SensorChain.measure: (omega, v, dv/dt) read at t_s."""
    dt = t_s - ss[C_LAST_T] if math.isfinite(ss[C_LAST_T]) else 0.0
    ss[C_LAST_T] = t_s
    if sp[N_PPR] > 0.0:
        ppr = sp[N_PPR]
        if dt <= 0.0 or not math.isfinite(ss[C_LAST_W]):
            ss[C_LAST_W] = omega
            ss[C_LAST_COUNT] = _floor(ss[C_ANGLE] * ppr / (2.0 * math.pi))
            quantum = 2.0 * math.pi / ppr / 1e-3
            omega_m = quantum * _round(omega / quantum)
        else:
            ss[C_ANGLE] += 0.5 * (ss[C_LAST_W] + omega) * dt
            ss[C_LAST_W] = omega
            count = _floor(ss[C_ANGLE] * ppr / (2.0 * math.pi))
            pulses = count - ss[C_LAST_COUNT]
            ss[C_LAST_COUNT] = count
            omega_m = pulses * 2.0 * math.pi / ppr / dt
    else:
        omega_m = omega
    w_std = sp[N_WABS] + sp[N_WREL] * abs(omega)
    if w_std > 0.0:
        d, ss[C_WN] = _coloured(rng, ss, sp[N_WBAND], ss[C_WN], dt)
        omega_m += w_std * d
    if sp[N_QUANT] > 0.0:
        omega_m = sp[N_QUANT] * _round(omega_m / sp[N_QUANT])
    if sp[N_DELAY] > 0.0:
        tail = int(ss[C_TAIL])
        dl_t[tail] = t_s
        dl_v[tail] = v
        tail += 1
        ss[C_TAIL] = tail
        head = int(ss[C_HEAD])
        cutoff = t_s - sp[N_DELAY]
        while tail - head > 1 and dl_t[head + 1] <= cutoff + 1e-12:
            head += 1
        ss[C_HEAD] = head
        v_read = dl_v[head]
    else:
        v_read = v
    v_std = sp[N_VABS] + sp[N_VREL] * abs(v_read)
    if v_std > 0.0:
        d, ss[C_VN] = _coloured(rng, ss, sp[N_VBAND], ss[C_VN], dt)
        v_out = v_read + v_std * d
    else:
        v_out = v_read
    if sp[N_ACC] > 0.0:
        accel += sp[N_ACC] * _std_normal(rng, ss)
    if sp[N_OUTP] > 0.0:
        omega_m = _outlier(rng2, ss, sp[N_OUTP], sp[N_OUTR], omega_m)
        v_out = _outlier(rng2, ss, sp[N_OUTP], sp[N_OUTR], v_out)
    return omega_m, v_out, accel


# -- the estimation stage (AxleEstimator) ------------------------------------------------------------
@_njit
def _est_hand_on(passthrough, ep, es, omega, v, accel, dt_s, reset):
    r = ep[Q_R]
    s_prev = es[X_SLIP]
    if reset:
        es[X_RUN] = 0.0
        es[X_TPREV] = math.nan
    es[X_STATUS] = 2.0 if passthrough and not reset else 0.0
    es[X_OMEGA], es[X_V] = omega, v
    es[X_ACC] = accel if math.isfinite(accel) else 0.0
    es[X_FOUT] = math.nan
    if math.isfinite(v) and math.isfinite(omega):
        vmin = ep[Q_VMIN]
        den = v if abs(v) >= vmin else math.copysign(vmin, v)
        es[X_SLIP] = (omega * r - v) / den
    else:
        es[X_SLIP] = math.nan
    if math.isfinite(s_prev) and math.isfinite(es[X_SLIP]) and dt_s > 0.0 and not reset:
        es[X_SRATE] = (es[X_SLIP] - s_prev) / dt_s
    else:
        es[X_SRATE] = 0.0 if math.isfinite(es[X_SLIP]) else math.nan


@_njit
def _est_start(ep, es, omega, v, torque_nm):
    es[X_W], es[X_VV] = omega, v
    es[X_F] = (torque_nm - ep[Q_BT] * omega) / ep[Q_R]
    es[X_P11], es[X_P12], es[X_P13] = ep[Q_RW] ** 2, 0.0, 0.0
    es[X_P22], es[X_P23] = ep[Q_RV] ** 2, 0.0
    es[X_P33] = ep[Q_PRIOR] ** 2
    es[X_REJ0] = es[X_REJ1] = es[X_REJ2] = 0.0
    es[X_RUN] = 1.0
    es[X_STATUS] = 0.0
    es[X_RESETS] += 1.0


@_njit_inline
def _est_predict(ep, es, torque_nm, h):
    r, j, mass = ep[Q_R], ep[Q_J], ep[Q_M]
    t_in = 0.5 * (torque_nm + es[X_TPREV]) if math.isfinite(es[X_TPREV]) else torque_nm
    w, v, f = es[X_W], es[X_VV], es[X_F]
    es[X_W] = w + h * (t_in - r * f - ep[Q_BT] * w) / j
    es[X_VV] = v + h * (f - _res0(ep[Q_CF], ep[Q_AF], ep[Q_BF], v)) / mass
    f11 = 1.0 - h * ep[Q_BT] / j
    f13 = -h * r / j
    f22 = 1.0 - h * (ep[Q_AF] + 2.0 * ep[Q_BF] * abs(v)) / mass
    f23 = h / mass
    p11, p12, p13, p22, p23, p33 = es[X_P11], es[X_P12], es[X_P13], es[X_P22], es[X_P23], es[X_P33]
    a11 = f11 * p11 + f13 * p13
    a12 = f11 * p12 + f13 * p23
    a13 = f11 * p13 + f13 * p33
    b22 = f22 * p22 + f23 * p23
    b23 = f22 * p23 + f23 * p33
    q_w = h * ep[Q_TN] / j
    es[X_P11] = a11 * f11 + a13 * f13 + q_w * q_w
    es[X_P12] = a12 * f22 + a13 * f23
    es[X_P13] = a13
    es[X_P22] = b22 * f22 + b23 * f23 + ep[Q_VD] ** 2 * h
    es[X_P23] = b23
    es[X_P33] = p33 + ep[Q_FD] ** 2 * h


@_njit_inline
def _est_update(ep, es, channel, innovation, h1, h2, h3, r_var):
    p11, p12, p13, p22, p23, p33 = es[X_P11], es[X_P12], es[X_P13], es[X_P22], es[X_P23], es[X_P33]
    ph1 = p11 * h1 + p12 * h2 + p13 * h3
    ph2 = p12 * h1 + p22 * h2 + p23 * h3
    ph3 = p13 * h1 + p23 * h2 + p33 * h3
    s = h1 * ph1 + h2 * ph2 + h3 * ph3 + r_var
    gate = ep[Q_GATE]
    if gate > 0.0 and innovation * innovation > gate * gate * s:
        if es[X_REJ0 + channel] < 25.0:  # kalman.GATE_RELEASE
            es[X_REJ0 + channel] += 1.0
            es[X_REJECTED] += 1.0
            return
    es[X_REJ0 + channel] = 0.0
    k1, k2, k3 = ph1 / s, ph2 / s, ph3 / s
    es[X_W] += k1 * innovation
    es[X_VV] += k2 * innovation
    es[X_F] += k3 * innovation
    es[X_P11] = p11 - k1 * ph1
    es[X_P12] = p12 - k1 * ph2
    es[X_P13] = p13 - k1 * ph3
    es[X_P22] = p22 - k2 * ph2
    es[X_P23] = p23 - k2 * ph3
    es[X_P33] = p33 - k3 * ph3


@_njit_inline
def _est_correct(ep, es, omega, v_meas, accel):
    mass = ep[Q_M]
    _est_update(ep, es, 0, omega - es[X_W], 1.0, 0.0, 0.0, ep[Q_RW] ** 2)
    d = -(ep[Q_AF] + 2.0 * ep[Q_BF] * abs(es[X_VV])) / mass
    delay = ep[Q_DELAY]
    if delay > 0.0:
        predicted = es[X_VV] - delay * (es[X_F] - _res0(ep[Q_CF], ep[Q_AF], ep[Q_BF], es[X_VV])) / mass
        _est_update(ep, es, 1, v_meas - predicted, 0.0, 1.0 - delay * d, -delay / mass, ep[Q_RV] ** 2)
    else:
        _est_update(ep, es, 1, v_meas - es[X_VV], 0.0, 1.0, 0.0, ep[Q_RV] ** 2)
    if ep[Q_RA] > 0.0 and math.isfinite(accel):
        predicted = (es[X_F] - _res0(ep[Q_CF], ep[Q_AF], ep[Q_BF], es[X_VV])) / mass
        _est_update(ep, es, 2, accel - predicted, 0.0, d, 1.0 / mass, ep[Q_RA] ** 2)


@_njit_inline
def _est_healthy(ep, es):
    for i in (X_W, X_VV, X_F, X_P11, X_P12, X_P13, X_P22, X_P23, X_P33):
        if not math.isfinite(es[i]):
            return False
    return es[X_P11] > 0.0 and es[X_P22] > 0.0 and es[X_P33] > 0.0 and abs(es[X_VV]) > 0.5 * ep[Q_VMIN]


@_njit_inline
def _est_outputs(ep, es, torque_nm):
    r = ep[Q_R]
    w, v, f = es[X_W], es[X_VV], es[X_F]
    es[X_OMEGA], es[X_V], es[X_FOUT] = w, v, f
    w_rate = (torque_nm - r * f - ep[Q_BT] * w) / ep[Q_J]
    v_rate = (f - _res0(ep[Q_CF], ep[Q_AF], ep[Q_BF], v)) / ep[Q_M]
    s = (w * r - v) / v
    es[X_ACC] = v_rate
    es[X_SLIP] = s
    es[X_SRATE] = (r * w_rate - (1.0 + s) * v_rate) / v


@_njit
def _est_step(passthrough, ep, es, omega, v, accel, torque_nm, dt_s):
    """AxleEstimator.step: the estimate is left in es."""
    ok = (math.isfinite(omega) and math.isfinite(v) and math.isfinite(torque_nm) and math.isfinite(dt_s)
          and dt_s > 0.0 and ep[Q_VMIN] < abs(v) < ep[Q_VMAX])
    if not ok:
        _est_hand_on(passthrough, ep, es, omega, v, accel, dt_s, True)
        return
    if passthrough:
        _est_hand_on(passthrough, ep, es, omega, v, accel, dt_s, False)
        return
    if es[X_RUN] == 0.0:
        _est_start(ep, es, omega, v, torque_nm)
    else:
        _est_predict(ep, es, torque_nm, dt_s)
        _est_correct(ep, es, omega, v, accel)
        es[X_STATUS] = 1.0
        if not _est_healthy(ep, es):
            _est_start(ep, es, omega, v, torque_nm)
    es[X_TPREV] = torque_nm
    _est_outputs(ep, es, torque_nm)
    if not (math.isfinite(es[X_SRATE]) and math.isfinite(es[X_ACC])):
        _est_start(ep, es, omega, v, torque_nm)
        _est_outputs(ep, es, torque_nm)


# -- the law (SlipLaw.step and its parts) -------------------------------------------------------------
@_njit
def _ramp(lp, ls, status, s_d, dt_s):
    if status != _BELOW and status != _ABOVE or not math.isfinite(s_d):
        target = 0.0
    else:
        target = math.copysign(lp[L_GUARD], s_d) if s_d != 0.0 else 0.0
        if s_d < 0.0 and lp[L_HANDOVER] > lp[L_VMIN]:
            target = -math.copysign(max(lp[L_GUARD], lp[L_HOLD]), ls[S_DIR])
    step = lp[L_RAMP] * (dt_s if math.isfinite(dt_s) and dt_s > 0.0 else 0.0)
    delta = min(max(target - ls[S_OUT], -step), step)
    ls[S_CMD] = ls[S_OUT] = ls[S_OUT] + delta
    ls[S_STATUS] = status
    ls[S_INBAND] = 0.0
    return ls[S_CMD]


@_njit
def _reset_law(adaptive, ls):
    """SlipLaw.reset + the law's own reset (AdaptiveSlipController / SlipPI)."""
    ls[S_CMD] = ls[S_OUT] = 0.0
    ls[S_STATUS] = _BELOW
    ls[S_S] = ls[S_SD] = ls[S_ERR] = ls[S_TND] = ls[S_TERR] = math.nan
    ls[S_INBAND] = 0.0
    ls[S_HANDOVER] = math.nan
    ls[S_LOCK] = 0.0
    ls[S_DIR] = 1.0
    ls[S_OPREV] = ls[S_ORATE] = math.nan
    ls[S_DT] = 0.0
    ls[S_TQ] = 0.0
    if adaptive:
        ls[S_TH0] = ls[S_TH1] = ls[S_TH2] = 1.0
        ls[S_A0] = ls[S_A1] = 1.0
        ls[S_XI0] = ls[S_XI1] = ls[S_XI2] = math.nan
        ls[S_VF] = math.nan
    else:
        ls[S_INT] = 0.0
        ls[S_PIE] = 0.0


@_njit
def _restart(adaptive, lp, ls, s_d, dt_s):
    command, output = ls[S_CMD], ls[S_OUT]
    restarts = ls[S_RESTARTS]
    _reset_law(adaptive, ls)
    ls[S_CMD], ls[S_OUT] = command, output
    ls[S_RESTARTS] = restarts + 1.0
    return _ramp(lp, ls, _INVALID, s_d, dt_s)


@_njit_inline
def _taper(lp, ls, t_z, v_m_s, s_d):
    speed = abs(v_m_s)
    if s_d >= 0.0 or lp[L_HANDOVER] <= lp[L_VMIN] or speed >= lp[L_HANDOVER]:
        ls[S_HANDOVER] = math.nan
        return t_z
    if not math.isfinite(ls[S_HANDOVER]):
        ls[S_HANDOVER] = max(abs(ls[S_TQ]), lp[L_HOLD])
    frac = (speed - lp[L_VMIN]) / (lp[L_HANDOVER] - lp[L_VMIN])
    cap = lp[L_HOLD] + (ls[S_HANDOVER] - lp[L_HOLD]) * frac
    return min(max(t_z, -cap), cap)


@_njit_inline
def _counter_drop(b, carried, lag, t_max, inertia):
    """railslip_control.laws.base.counter_drop_rad_s."""
    c, g = max(carried, 0.0), 10.0  # LOCK_COUNTER_GAIN
    if b <= c or lag <= 0.0:
        return 0.0
    b1 = t_max / g
    area = 0.0
    if b > b1:
        b_e = max(b1, c)
        area += (b - b_e) - (t_max + c) * math.log((t_max + b) / (t_max + b_e))
    if c < b1:
        b_s = min(b, b1)
        area += ((b_s - c) - (c * math.log(b_s / c) if c > 0.0 else 0.0)) / (1.0 + g)
    return lag * area / inertia


@_njit
def _brake_safety(lp, ls, t_z, omega, v, torque_nm, s_d):
    """SlipLaw._brake_safety."""
    finite = math.isfinite(omega) and math.isfinite(v)
    rate = ls[S_ORATE]
    if finite and math.isfinite(ls[S_OPREV]) and ls[S_DT] > 0.0:
        raw = (omega - ls[S_OPREV]) / ls[S_DT]
        rate = raw if not math.isfinite(rate) else rate + (raw - rate) * min(1.0, ls[S_DT] / 0.005)
    ls[S_OPREV] = omega if finite else math.nan
    ls[S_ORATE] = rate if finite else math.nan
    if lp[L_LOCK] <= 0.0 or not finite or v == 0.0 or s_d >= 0.0:
        ls[S_LOCK] = 0.0
        ls[S_OUT] = t_z
        return t_z
    direction = 1.0 if v > 0.0 else -1.0
    braking_nm = max(0.0, -direction * torque_nm) if math.isfinite(torque_nm) else 0.0
    speed = omega * direction
    t_max, lag, inertia = lp[L_TMAX], lp[L_DLAG], lp[L_J]
    ahead, carried = speed, 0.0
    if math.isfinite(rate):
        decel = min(rate * direction, 0.0)
        ahead = speed + decel * (lag * math.log1p(braking_nm / t_max) + 0.005 + ls[S_DT])
        carried = lp[L_LOCKRHO] * max(0.0, braking_nm + inertia * rate * direction)
    floor = (1.0 - lp[L_LOCK]) * abs(v) / lp[L_R]
    envelope = lp[L_ENV] != 0.0
    if speed < floor or ahead < floor or envelope and _counter_drop(braking_nm, carried, lag, t_max, inertia) > max(
            speed, 0.0):
        t_z = direction * min(t_max, 10.0 * braking_nm)
        ls[S_LOCK] = 1.0
        ls[S_OUT] = t_z
        return t_z
    ls[S_LOCK] = 0.0
    want = -direction * t_z
    if envelope and want > braking_nm and lag > 0.0 and ls[S_DT] > 0.0:
        follow = -math.expm1(-ls[S_DT] / lag)
        budget = 0.9 * speed  # LOCK_ENVELOPE
        if _counter_drop(braking_nm + (want - braking_nm) * follow, carried, lag, t_max, inertia) > budget:
            lo, hi = braking_nm, want
            if _counter_drop(lo, carried, lag, t_max, inertia) > budget:
                hi = lo
            for _ in range(40):  # LOCK_ENVELOPE_ITERATIONS
                if hi - lo <= 1.0:
                    break
                mid = 0.5 * (lo + hi)
                if _counter_drop(mid, carried, lag, t_max, inertia) <= budget:
                    lo = mid
                else:
                    hi = mid
            t_z = -direction * max(0.0, braking_nm + (lo - braking_nm) / follow)
    ls[S_OUT] = t_z
    return t_z


@_njit_inline
def _track_adaptive(tracking, loop, lp, ls, omega, v, torque_nm, s_d, dt_s, accel, s_d_rate, sample):
    """AdaptiveSlipController._track: the raw command; (v_f, e, e_t, xi_a0, xi_a1, has_xi_a) in sample."""
    hz = lp[L_VFHZ]
    if hz > 0.0:
        if ls[S_INBAND] == 0.0 or not math.isfinite(ls[S_VF]):
            ls[S_VF] = v
        else:
            ls[S_VF] += (1.0 - math.exp(-2.0 * math.pi * hz * dt_s)) * (v - ls[S_VF])
        v = ls[S_VF]
    r, j, m = lp[L_R], lp[L_J], lp[L_M]
    s = (omega * r - v) / v
    mu0 = _mu59(lp[L_MU], lp[L_SMAX], lp[L_KAPPA], s)
    if tracking == 0:  # SlipTracking.outer, xi_f of (13)
        e = s - s_d
        inv_v = 1.0 / v
        xi0 = -inv_v * (r * r / j + (s + 1.0) / m) * lp[L_N0] * mu0
        xi1 = -r / j * inv_v * (lp[L_BT] * omega)
        xi2 = (s + 1.0) / m * inv_v * _res0(lp[L_CF], lp[L_AF], lp[L_BF], v)
        f_hat = ls[S_TH0] * xi0 + ls[S_TH1] * xi1 + ls[S_TH2] * xi2
        jv_r = j * v / r
        t_nd = jv_r * (-f_hat + s_d_rate - lp[L_K] * e)
        alpha = -e / jv_r
    else:  # SlipVelocityTracking.outer, xi_f of (48)
        e = (omega * r - v) - s_d * v
        xi0 = (-r * r / j - 1.0 / m) * lp[L_N0] * mu0
        xi1 = -r / j * (lp[L_BT] * omega)
        xi2 = _res0(lp[L_CF], lp[L_AF], lp[L_BF], v) / m
        f_hat = ls[S_TH0] * xi0 + ls[S_TH1] * xi1 + ls[S_TH2] * xi2
        v_sd_rate = s_d_rate * v + s_d * accel
        j_r = j / r
        t_nd = j_r * (-f_hat + v_sd_rate - lp[L_K] * e)
        alpha = -e / j_r
    if ls[S_INBAND] == 0.0:
        if loop != 0:
            ls[S_Y] = t_nd
        ls[S_INBAND] = 1.0
    xa0 = xa1 = math.nan
    has_xi_a = 0.0
    if loop == 0:  # TorqueInput
        t_z = t_nd
        e_t = torque_nm - t_nd
    elif loop == 1:  # KnownLag, (20)/(51)
        e_t = torque_nm - t_nd
        t_nd_rate = lp[L_BD] * (t_nd - ls[S_Y])
        t_z = lp[L_TAU0] / lp[L_GAMMA0] * (t_nd_rate + torque_nm / lp[L_TAU0] - lp[L_KT] * e_t + alpha)
    elif loop == 2:  # AdaptiveLag, (29), (30)/(53)
        e_t = torque_nm - t_nd
        xa0, xa1 = -(lp[L_BD] * (t_nd - ls[S_Y])), -lp[L_P1] * torque_nm
        t_z = (-(ls[S_A0] * xa0 + ls[S_A1] * xa1) - lp[L_KT] * e_t + alpha) / lp[L_P2]
        has_xi_a = 1.0
    else:  # CommandFilter, (34)-(37)/(55)
        z = ls[S_Y]
        e_t = torque_nm - z
        xa0, xa1 = lp[L_BETA] * (z - t_nd), -lp[L_P1] * torque_nm
        t_z = (-(ls[S_A0] * xa0 + ls[S_A1] * xa1) - lp[L_KFT] * e_t + alpha) / lp[L_P2]
        has_xi_a = 1.0
    sample[0], sample[1], sample[2], sample[3], sample[4], sample[5] = v, e, e_t, xa0, xa1, has_xi_a
    ls[S_S], ls[S_SD], ls[S_ERR], ls[S_TND], ls[S_TERR] = s, s_d, e, t_nd, e_t
    ls[S_XI0], ls[S_XI1], ls[S_XI2] = xi0, xi1, xi2
    return t_z


@_njit_inline
def _adapt_adaptive(tracking, loop, lp, ls, saturated, dt_s, sample, decay):
    """AdaptiveSlipController._adapt (steps 4-6); False where the readable one raises OverflowError."""
    v, e, e_t, xa0, xa1, has_xi_a = sample[0], sample[1], sample[2], sample[3], sample[4], sample[5]
    if not saturated:
        q = e_t / lp[L_TSCALE]
        q2 = q ** 2
        if math.isinf(q2) and math.isfinite(q):  # float ** 2 overflowing raises in CPython
            return False
        e_norm = math.sqrt(e * e + q2)
        leak = lp[L_SIGMA] * e_norm
        if tracking == 0 and lp[L_VREF] > 0.0:
            ratio = v / lp[L_VREF]
            scale = ratio * ratio
        else:
            scale = 1.0
        rate = dt_s * scale
        ls[S_TH0] += rate * lp[L_G0] * (e * ls[S_XI0] - leak * ls[S_TH0])
        ls[S_TH1] += rate * lp[L_G1] * (e * ls[S_XI1] - leak * ls[S_TH1])
        ls[S_TH2] += rate * lp[L_G2] * (e * ls[S_XI2] - leak * ls[S_TH2])
        if has_xi_a != 0.0:
            ls[S_A0] += dt_s * lp[L_U0] * (e_t * xa0 - leak * ls[S_A0])
            ls[S_A1] += dt_s * lp[L_U1] * (e_t * xa1 - leak * ls[S_A1])
    if loop != 0:
        u = ls[S_TND]
        ls[S_Y] = u + (ls[S_Y] - u) * decay
    return True


@_njit
def _law_step(adaptive, tracking, loop, lp, ls, omega, v, torque_nm, s_d, dt_s, accel, s_d_rate, sample, decay,
              omega_watched):
    """SlipLaw.step for the adaptive laws (adaptive = 1) and SlipPI (0): the command T_z; the braking safety
    watches ``omega_watched`` (SlipLaw.safety_wheel_speed_rad_s: the reading)."""
    ls[S_DT] = dt_s if math.isfinite(dt_s) else 0.0
    ls[S_TQ] = torque_nm if math.isfinite(torque_nm) else 0.0
    # the guard
    status = -1.0
    if not (math.isfinite(omega) and math.isfinite(v) and math.isfinite(torque_nm) and math.isfinite(s_d)
            and math.isfinite(dt_s) and math.isfinite(accel) and math.isfinite(s_d_rate)) or dt_s <= 0.0:
        status = _INVALID
    else:
        if v != 0.0:
            ls[S_DIR] = 1.0 if v > 0.0 else -1.0
        speed = abs(v)
        if speed <= lp[L_VMIN]:
            status = _BELOW
        elif speed >= lp[L_VMAX]:
            status = _ABOVE
    if status >= 0.0:
        return _brake_safety(lp, ls, _ramp(lp, ls, status, s_d, dt_s), omega_watched, v, torque_nm, s_d)
    if adaptive:
        raw = _track_adaptive(tracking, loop, lp, ls, omega, v, torque_nm, s_d, dt_s, accel, s_d_rate, sample)
    else:  # SlipPI._track
        s = (omega * lp[L_R] - v) / v
        e = s_d - s
        if ls[S_INBAND] == 0.0 and lp[L_KI] > 0.0:
            ls[S_INT] = (torque_nm - lp[L_FF] - lp[L_KP] * e) / lp[L_KI]
        ls[S_PIE] = e
        ls[S_S], ls[S_SD], ls[S_ERR] = s, s_d, -e
        raw = lp[L_FF] + lp[L_KP] * e + lp[L_KI] * (ls[S_INT] + e * dt_s)
    if not math.isfinite(raw):
        return _restart(adaptive, lp, ls, s_d, dt_s)
    t_max = lp[L_TMAX]
    saturated = True
    if raw > t_max:
        t_z = t_max
    elif raw < -t_max:
        t_z = -t_max
    else:
        t_z, saturated = raw, False
    t_z = _taper(lp, ls, t_z, v, s_d)
    if adaptive:
        if not _adapt_adaptive(tracking, loop, lp, ls, saturated, dt_s, sample, decay):
            return _restart(adaptive, lp, ls, s_d, dt_s)
        finite = True
        for i in (S_TH0, S_TH1, S_TH2, S_A0, S_A1):
            finite = finite and math.isfinite(ls[i])
    else:  # SlipPI._adapt: conditional integration
        e = ls[S_PIE]
        if not saturated or (raw > t_z) != (e > 0.0):
            ls[S_INT] += e * dt_s
        ls[S_TND] = t_z
        finite = math.isfinite(ls[S_INT])
    if not finite:
        return _restart(adaptive, lp, ls, s_d, dt_s)
    ls[S_CMD] = t_z
    ls[S_STATUS] = _SAT if saturated else _TRACK
    ls[S_INBAND] = 1.0
    return _brake_safety(lp, ls, t_z, omega_watched, v, torque_nm, s_d)


# -- the plant (EP07Bogie) -----------------------------------------------------------------------------
@_njit
def _curve_index(rc_t, t_s):
    """EP07BogieParams.curve_at as an index: -1 the base curve, else the last change at or before t."""
    idx = -1
    for i in range(rc_t.shape[0]):
        if rc_t[i] <= t_s:
            idx = i
    return idx


@_njit
def _set_curve(pv, base, rc_mu, rc_smax, rc_kappa, idx):
    if idx < 0:
        pv[E_MU], pv[E_SMAX], pv[E_KAPPA] = base[0], base[1], base[2]
    else:
        pv[E_MU], pv[E_SMAX], pv[E_KAPPA] = rc_mu[idx], rc_smax[idx], rc_kappa[idx]


@_njit_inline
def _profile(prof_t, prof_s, t):
    """SlipProfile.__call__: (s_d, ds_d/dt) at t."""
    if t <= prof_t[0]:
        return prof_s[0], 0.0
    for i in range(prof_t.shape[0] - 1):
        if t < prof_t[i + 1]:
            rate = (prof_s[i + 1] - prof_s[i]) / (prof_t[i + 1] - prof_t[i])
            return prof_s[i] + rate * (t - prof_t[i]), rate
    return prof_s[prof_s.shape[0] - 1], 0.0


@_njit
def _control(col, truth, omega_m, v_m, accel_m, torque_m, s_d, s_d_rate, dt, est_kind, ep, es, adaptive, tracking,
             loop, lp, ls, uses_accel, sup_state, law_r, sample, decay):
    """The runner's step after the plant's readings: estimation stage, law, the trace column (TRACE_FIELDS
    order; ``truth`` = t, slip, v, omega, T_N, F_a, available force, N, distance). Returns T_z."""
    nan = math.nan
    if est_kind > 0:
        _est_step(est_kind == 1, ep, es, omega_m, v_m, accel_m, torque_m, dt)
        w_in, v_in, a_in = es[X_OMEGA], es[X_V], es[X_ACC]
        e_w, e_v, e_s, e_r = es[X_OMEGA], es[X_V], es[X_SLIP], es[X_SRATE]
    else:
        w_in, v_in, a_in = omega_m, v_m, accel_m if uses_accel else 0.0
        e_w = e_v = e_s = e_r = nan
    t_z = _law_step(adaptive, tracking, loop, lp, ls, w_in, v_in, torque_m, s_d, dt, a_in, s_d_rate, sample, decay,
                    omega_m)
    if adaptive:
        fs = ls[S_Y] if loop != 0 else nan
        c_mu, c_f1, c_f2, a_1, a_2 = ls[S_TH0], ls[S_TH1], ls[S_TH2], ls[S_A0], ls[S_A1]
    else:
        fs = c_mu = c_f1 = c_f2 = a_1 = a_2 = nan
    slip_measured = (omega_m * law_r - v_m) / v_m if v_m != 0.0 else nan
    col[0], col[1], col[2], col[3], col[4], col[5], col[6] = truth[0], truth[1], s_d, truth[2], truth[3], t_z, truth[4]
    col[7], col[8], col[9], col[10], col[11], col[12] = ls[S_TND], fs, truth[5], truth[6], truth[7], truth[8]
    col[13], col[14], col[15], col[16], col[17] = c_mu, c_f1, c_f2, a_1, a_2
    col[18] = 1.0 if ls[S_STATUS] == _TRACK or ls[S_STATUS] == _SAT else 0.0
    col[19], col[20], col[21], col[22], col[23], col[24] = omega_m, v_m, slip_measured, accel_m, torque_m, s_d_rate
    col[25], col[26], col[27], col[28], col[29], col[30] = e_w, e_v, e_s, e_r, s_d, sup_state
    return t_z


@_njit
def closed_loop(k0, k1, block, ps, pv, base, friction, resistance, rc_t, rc_mu, rc_smax, rc_kappa, n_sub, h,
                rng, rng2, sp, ss, dl_t, dl_v, est_kind, ep, es, law_kind, tracking, loop, lp, ls,
                uses_accel, sup_state, stop_below, prof_t, prof_s, dt, law_r):
    """Control steps k0 .. k1-1 of run_closed_loop on the EP07 bogie (its loop body, in its order).
    Returns (the step it stopped before, 0) or (k, 1) when the law gave a non-finite command at k."""
    # the arrays untracked (_untracked): the step's views and calls take no atomic reference counts (one-case
    # kernel 2.26-2.39 -> 1.60-1.68 us a period, A/B in one window)
    block, ps, pv, friction, resistance = _untracked(block), _untracked(ps), _untracked(pv), _untracked(friction), \
        _untracked(resistance)
    sp, ss, dl_t, dl_v, ep, es, lp, ls = _untracked(sp), _untracked(ss), _untracked(dl_t), _untracked(dl_v), \
        _untracked(ep), _untracked(es), _untracked(lp), _untracked(ls)
    sample = np.empty(6)
    rhs_out = np.empty(4)
    truth = np.empty(9)
    work = np.empty((5, 4))
    x = ps[:4]  # the plant state, a view
    decay = math.exp(-(lp[L_BETA] if loop == 3 else lp[L_BD]) * dt)
    adaptive = law_kind == 1
    curve = int(ps[P_CURVE])  # the curve pv holds (set only when it changes: setting it every step cost 0.2 us)
    _set_curve(pv, base, rc_mu, rc_smax, rc_kappa, curve)
    for k in range(k0, k1):
        t = ps[P_T]
        # plant.measure(): the acceleration with the command and curve of the last period (pv holds it)
        _ep07_rhs(t, x, ps[P_CMD], pv, friction, resistance, rhs_out)
        omega_m, v_m, accel_m = _measure(rng, rng2, sp, ss, dl_t, dl_v, t, x[0], x[1], rhs_out[1])
        torque_m = x[2]
        # plant.truth()
        omega, v = x[0], x[1]
        sreg = pv[E_SREG]
        den = v if abs(v) >= sreg else math.copysign(sreg, v)
        s_true = (omega * pv[E_R] - v) / den
        idx = _curve_index(rc_t, t) if rc_t.shape[0] > 0 else -1  # the curve at t: truth and this period's step
        if idx != curve:
            _set_curve(pv, base, rc_mu, rc_smax, rc_kappa, idx)
            curve = idx
        factor = (7.5 / (3.6 * abs(v) + 44.0) + 0.161) / _CK_AT_REST if pv[E_CK] != 0.0 else 1.0
        mu = _mu59(pv[E_MU], pv[E_SMAX], pv[E_KAPPA], s_true) * factor
        normal = pv[E_N0] * (1.0 + pv[E_OSC] * math.sin(2.0 * math.pi * pv[E_FN] * t))
        if stop_below == stop_below and abs(v) < stop_below:
            return k, 0
        truth[0], truth[1], truth[2], truth[3], truth[4] = t, s_true, v, omega, x[2]
        truth[5], truth[6], truth[7], truth[8] = mu * normal, pv[E_MU] * factor * normal, normal, x[3]
        s_d, s_d_rate = _profile(prof_t, prof_s, t)
        t_z = _control(block[:, k], truth, omega_m, v_m, accel_m, torque_m, s_d, s_d_rate, dt, est_kind, ep, es,
                       adaptive, tracking, loop, lp, ls, uses_accel, sup_state, law_r, sample, decay)
        # plant.step(t_z, dt)
        if not math.isfinite(t_z):
            return k, 1
        ps[P_CMD] = t_z
        ps[P_CURVE] = idx
        if pv[E_LAG] == 0.0:
            x[2] = pv[E_GAIN] * t_z
        ep07_rk4_into(t, x, t_z, h, n_sub, pv, friction, resistance, work)
        ps[P_T] = t + dt
    return k1, 0


@_njit
def rig_closed_loop(k0, k1, block, ps, pv, quantum, current_noise, n_sub, h, rng, est_kind, ep, es, law_kind,
                    tracking, loop, lp, ls, uses_accel, sup_state, stop_below, prof_t, prof_s, dt, law_r):
    """As closed_loop, on the PMSM rig (PMSMRig.measure/truth/step; ps = x[0..6], t, command, i_d, i_q
    measured last)."""
    block, ps, pv, ep, es, lp, ls = _untracked(block), _untracked(ps), _untracked(pv), _untracked(ep), \
        _untracked(es), _untracked(lp), _untracked(ls)
    sample = np.empty(6)
    rhs_out = np.empty(7)
    truth = np.empty(9)
    work = np.empty((5, 7))
    x = ps[:7]
    t_i, c_i = 7, 8
    decay = math.exp(-(lp[L_BETA] if loop == 3 else lp[L_BD]) * dt)
    adaptive = law_kind == 1
    r1, r2 = pv[RP_R1], pv[RP_R2]
    for k in range(k0, k1):
        t = ps[t_i]
        # PMSMRig.measure()
        omega_1 = quantum * _round(x[0] / quantum) if quantum > 0.0 else x[0]
        omega_2 = quantum * _round(x[1] / quantum) if quantum > 0.0 else x[1]
        _rig_rhs(t, x, ps[c_i], pv, rhs_out)
        accel_m = rhs_out[1] * r2
        i_d, i_q = x[2], x[3]
        if current_noise > 0.0:
            i_d += current_noise * rng.standard_normal()
            i_q += current_noise * rng.standard_normal()
        ps[9], ps[10] = i_d, i_q
        pp, psi, l_d, l_q = pv[RP_PP], pv[RP_PSI], pv[RP_LD], pv[RP_LQ]
        torque_m = 1.5 * pp * (psi * i_q + (l_d - l_q) * i_d * i_q)
        omega_m, v_m = omega_1, omega_2 * r2
        # PMSMRig.truth()
        v = x[1] * r2
        sreg = pv[RP_SREG]
        den = v if abs(v) >= sreg else math.copysign(sreg, v)
        s_true = (x[0] * r1 - v) / den
        normal = pv[RP_N] * (1.0 + pv[RP_OSC] * math.sin(2.0 * math.pi * pv[RP_FN] * t))
        mu = _mu59(pv[RP_MU], pv[RP_SMAX], pv[RP_KAPPA], s_true)
        if stop_below == stop_below and abs(v) < stop_below:
            return k, 0
        truth[0], truth[1], truth[2], truth[3] = t, s_true, v, x[0]
        truth[4] = 1.5 * pp * (psi * x[3] + (l_d - l_q) * x[2] * x[3])
        truth[5], truth[6], truth[7], truth[8] = mu * normal, pv[RP_MU] * normal, normal, x[6]
        s_d, s_d_rate = _profile(prof_t, prof_s, t)
        t_z = _control(block[:, k], truth, omega_m, v_m, accel_m, torque_m, s_d, s_d_rate, dt, est_kind, ep, es,
                       adaptive, tracking, loop, lp, ls, uses_accel, sup_state, law_r, sample, decay)
        if not math.isfinite(t_z):
            return k, 1
        ps[c_i] = t_z
        rig_rk4_into(t, x, t_z, h, n_sub, pv, work)
        ps[t_i] = t + dt
    return k1, 0


# -- a batch of EP07 cases in lock step (closed_loop_batch) --------------------------------------------
# The plant's RK4 sub-steps of the whole batch run as loops over the cases that LLVM vectorises (state and
# parameters as arrays over the cases, structure of arrays; numba's numpy error model, so no zero-division
# branch stops the vectoriser: batch_key admits only parameters where no division by zero can happen);
# a sub-step's four stages in one loop, the look-up tables read through each case's seated segment (a look-up
# with a data-dependent index does not vectorise: no gather on this CPU). The arithmetic is ep07_rk4_into's,
# operation for operation (eq. (59) with kappa = 2 written out as _mu59 does it), so a case's state is the
# one-case kernel's bit for bit.
if compiled.AVAILABLE:
    from numba.extending import intrinsic as _intrinsic

    _njit_vec = numba.njit(cache=True, nogil=True, error_model="numpy")
    _njit_vec_inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")

    @_intrinsic
    def _data_pointer(typingctx, arr):
        """The data pointer of a C-contiguous array (for numba.carray); another layout does not compile."""
        if not isinstance(arr, _types.Array) or arr.layout != "C":
            raise numba.core.errors.TypingError(f"_untracked needs a C-contiguous array, got {arr}")

        def codegen(context, builder, signature, args):
            return context.make_array(signature.args[0])(context, builder, args[0]).data
        return _types.CPointer(arr.dtype)(arr), codegen

    @_njit_inline
    def _untracked(a):
        """``a`` (C-contiguous) as an array without a reference-counted owner, for the batch loop's row and
        column views: a view of a tracked array costs two atomic reference-count operations, and the batch
        made ~12 a case and period (measured: a third of the loop's time). The caller keeps ``a`` alive: an
        argument of the compiled function, not a local array (numba frees a local after its last use, which may be
        this call, and a later allocation then reuses its memory under the view)."""
        return numba.carray(_data_pointer(a), a.shape)
else:  # pragma: no cover - without numba nothing here is called
    _njit_vec = _njit_vec_inline = _njit

    def _untracked(a):
        return a


@_njit_vec_inline
def _b_table(values, dx, x, last):
    """_table (OddLookupTable.__call__) with the last index given."""
    a = abs(x)
    pos = a / dx
    i = int(pos) if pos < last else last  # min(int(pos), last), and last for an infinite or NaN x (int() of it: UB)
    y0 = values[i]
    y = y0 + (values[i + 1] - y0) * (pos - i)
    return y if x >= 0.0 else -y


# the index _b_table reads for |x| / dx = pos (pos in [LO, HI)) with that segment's values[i] (Y0) and
# values[i + 1] - values[i] (DY): rows 0-3 the friction table's, rows 4-7 the resistance table's (TC)
_SEG_TOP = 2.0**62  # below it int(pos) is exact, so every pos in [last, _SEG_TOP) clamps to ``last``


@_njit_vec_inline
def _b_seat(values, dx, x, last, TC, row, c):
    """Case c's segment of ``values`` at x into TC[row:row + 4, c] (what _b_table reads there); a position
    _b_table would not clamp to a segment (negative, NaN, beyond _SEG_TOP) matches no pos."""
    pos = abs(x) / dx
    if pos >= 0.0 and pos < _SEG_TOP:
        i = int(pos)
        if i > last:
            i = last
        y0 = values[i]
        TC[row, c] = float(i)
        TC[row + 1, c] = float(i + 1) if i < last else _SEG_TOP
        TC[row + 2, c] = y0
        TC[row + 3, c] = values[i + 1] - y0
    else:
        TC[row, c] = math.inf
        TC[row + 1, c] = -math.inf


@_njit_vec_inline
def _b_seat_all(X, P, fv, rv, fdx, rdx, fl, rl, TC):
    """Every case's table segments at its state (omega X[0], v X[1]) into TC; whether any case of the batch
    has the Curtius-Kniffler factor."""
    ck_any = False
    for c in range(X.shape[1]):
        ck_any = ck_any or P[E_CK, c] != 0.0
        _b_seat(fv, fdx, X[0, c], fl, TC, 0, c)
        _b_seat(rv, rdx, X[1, c], rl, TC, 4, c)
    return ck_any


@_njit_vec_inline
def _b_rhs(w, v, t_n, u, normal, r, j, m, lag, gain, mu_max, smax, ck, sreg, t_f, f_f, ck_on):
    """_ep07_rhs_s (kappa = 2: _mu59 written out), the tables' values t_f (friction at w) and f_f
    (resistance at v) given; branches as selects, the same operations in the same order. ``ck_on`` False
    (a literal: no case of the batch has the Curtius-Kniffler factor) skips its two divisions, which a
    select computes for every case otherwise (measured: 0.25 -> 0.20 us a case and period)."""
    den = v if abs(v) >= sreg else math.copysign(sreg, v)
    s = (w * r - v) / den
    if ck_on:
        factor = (7.5 / (3.6 * abs(v) + 44.0) + 0.161) / _CK_AT_REST if ck != 0.0 else 1.0
    else:
        factor = 1.0
    a = abs(s)
    mu = 2.0 * mu_max * smax * a / (smax * smax + a * a)
    mu = mu if s >= 0.0 else -mu
    f_a = mu * factor * normal
    return (t_n - r * f_a - t_f) / j, (f_a - f_f) / m, (gain * u - t_n) / lag if lag > 0.0 else 0.0, v


@_njit_vec_inline
def _b_seated(TC, c, w, v, fdx, rdx):
    """_table's friction (at w) and resistance (at v) values read through case c's seated segments (TC,
    _b_seat): y0 + (values[i + 1] - y0) * (pos - i) and the sign, as _b_table computes them, and whether
    both positions lie in their segments (otherwise the values are not _b_table's)."""
    pw, pv = abs(w) / fdx, abs(v) / rdx
    yw = TC[2, c] + TC[3, c] * (pw - TC[0, c])
    yv = TC[6, c] + TC[7, c] * (pv - TC[4, c])
    inside = (pw >= TC[0, c]) & (pw < TC[1, c]) & (pv >= TC[4, c]) & (pv < TC[5, c])
    return yw if w >= 0.0 else -yw, yv if v >= 0.0 else -yv, inside


@_njit_vec_inline
def _b_looked_up(fv, rv, fdx, rdx, fl, rl, w, v):
    """_table's friction (at w) and resistance (at v) values, looked up."""
    return _b_table(fv, fdx, w, fl), _b_table(rv, rdx, v, rl), True


@_njit_vec_inline
def _b_sub_step(X, U, P, TC, c, h, n_t, n_h, n_e, seated, ck_on, fv, rv, fdx, rdx, fl, rl):
    """One RK4 sub-step of case c (ep07_rk4_into's loop body, operation for operation): the new state, and
    whether every look-up went through a seated segment (seated) or was looked up (not seated)."""
    r, j, m, lag, gain, mu_max, smax, ck, sreg = P[E_R, c], P[E_J, c], P[E_M, c], P[E_LAG, c], P[E_GAIN, c], \
        P[E_MU, c], P[E_SMAX, c], P[E_CK, c], P[E_SREG, c]
    w, v, tn, d, u = X[0, c], X[1, c], X[2, c], X[3, c], U[c]
    t_f, f_f, ok1 = _b_seated(TC, c, w, v, fdx, rdx) if seated else _b_looked_up(fv, rv, fdx, rdx, fl, rl, w, v)
    a0, a1, a2, a3 = _b_rhs(w, v, tn, u, n_t, r, j, m, lag, gain, mu_max, smax, ck, sreg, t_f, f_f, ck_on)
    w2, v2 = w + 0.5 * h * a0, v + 0.5 * h * a1
    t_f, f_f, ok2 = _b_seated(TC, c, w2, v2, fdx, rdx) if seated else _b_looked_up(fv, rv, fdx, rdx, fl, rl, w2, v2)
    b0, b1, b2, b3 = _b_rhs(w2, v2, tn + 0.5 * h * a2, u, n_h, r, j, m, lag, gain, mu_max, smax, ck, sreg, t_f, f_f, ck_on)
    w3, v3 = w + 0.5 * h * b0, v + 0.5 * h * b1
    t_f, f_f, ok3 = _b_seated(TC, c, w3, v3, fdx, rdx) if seated else _b_looked_up(fv, rv, fdx, rdx, fl, rl, w3, v3)
    c0, c1, c2, c3 = _b_rhs(w3, v3, tn + 0.5 * h * b2, u, n_h, r, j, m, lag, gain, mu_max, smax, ck, sreg, t_f, f_f, ck_on)
    w4, v4 = w + h * c0, v + h * c1
    t_f, f_f, ok4 = _b_seated(TC, c, w4, v4, fdx, rdx) if seated else _b_looked_up(fv, rv, fdx, rdx, fl, rl, w4, v4)
    d0, d1, d2, d3 = _b_rhs(w4, v4, tn + h * c2, u, n_e, r, j, m, lag, gain, mu_max, smax, ck, sreg, t_f, f_f, ck_on)
    return (w + h / 6.0 * (a0 + 2.0 * b0 + 2.0 * c0 + d0), v + h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
            tn + h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2), d + h / 6.0 * (a3 + 2.0 * b3 + 2.0 * c3 + d3),
            ok1 & ok2 & ok3 & ok4)


@_njit_vec_inline
def _b_seated_sub_steps(X, U, P, TC, MISS, h, NT, NH, NE, fv, rv, fdx, rdx, fl, rl, ck_on):
    """One sub-step of every case through the seated segments, in one loop over the cases (vectorised); a
    case whose look-ups left a segment keeps its state and is marked in MISS. Returns how many were."""
    misses = 0
    for c in range(X.shape[1]):
        w, v, tn, d, ok = _b_sub_step(X, U, P, TC, c, h, NT[c], NH[c], NE[c], True, ck_on, fv, rv, fdx, rdx, fl, rl)
        X[0, c] = w if ok else X[0, c]
        X[1, c] = v if ok else X[1, c]
        X[2, c] = tn if ok else X[2, c]
        X[3, c] = d if ok else X[3, c]
        m = 0 if ok else 1
        MISS[c] = m
        misses += m
    return misses


@_njit_vec
def _b_rk4(X, U, t_s, h, n_sub, P, fv, rv, uniform, NT, NH, NE, TC, MISS):
    """ep07_rk4_into for every case (column c of X, command U[c], N(t_s) in NT[c]) from the shared time t_s.

    Each sub-step is one loop over the cases that LLVM vectorises: the table look-ups of its four stages read
    each case's seated segment (TC, 8 x cases, seated here at the period's start: within a 1 ms period the
    state rarely crosses a table point), contiguous reads instead of look-ups with a data-dependent index,
    which do not vectorise (no gather on this CPU). A case whose sub-step left a segment keeps its state in
    that loop (MISS) and is computed again with the look-ups, then re-seated: the same bits either way."""
    nc = X.shape[1]
    fdx, rdx = P[E_FDX, 0], P[E_RDX, 0]
    fl, rl = fv.shape[0] - 2, rv.shape[0] - 2
    ck_any = _b_seat_all(X, P, fv, rv, fdx, rdx, fl, rl, TC)
    tt = t_s  # NT holds N(t_s) of every case
    for _s in range(n_sub):
        if uniform:  # one N(t) frequency in the batch: the sine once, the same expression
            sh = math.sin(2.0 * math.pi * P[E_FN, 0] * (tt + 0.5 * h))
            se = math.sin(2.0 * math.pi * P[E_FN, 0] * (tt + h))
            for c in range(nc):
                NH[c] = P[E_N0, c] * (1.0 + P[E_OSC, c] * sh)
                NE[c] = P[E_N0, c] * (1.0 + P[E_OSC, c] * se)
        else:
            for c in range(nc):
                NH[c] = P[E_N0, c] * (1.0 + P[E_OSC, c] * math.sin(2.0 * math.pi * P[E_FN, c] * (tt + 0.5 * h)))
                NE[c] = P[E_N0, c] * (1.0 + P[E_OSC, c] * math.sin(2.0 * math.pi * P[E_FN, c] * (tt + h)))
        misses = _b_seated_sub_steps(X, U, P, TC, MISS, h, NT, NH, NE, fv, rv, fdx, rdx, fl, rl, True) if ck_any \
            else _b_seated_sub_steps(X, U, P, TC, MISS, h, NT, NH, NE, fv, rv, fdx, rdx, fl, rl, False)
        if misses:
            for c in range(nc):
                if MISS[c]:
                    w, v, tn, d, _ok = _b_sub_step(X, U, P, TC, c, h, NT[c], NH[c], NE[c], False, True, fv, rv,
                                                   fdx, rdx, fl, rl)
                    X[0, c], X[1, c], X[2, c], X[3, c] = w, v, tn, d
                    _b_seat(fv, fdx, w, fl, TC, 0, c)
                    _b_seat(rv, rdx, v, rl, TC, 4, c)
        tt += h
        for c in range(nc):
            NT[c] = NE[c]


@_njit_vec
def _b_measured_accel(X, U, P, fv, rv, uniform, sine, t, NT, ACC, TC, MISS):
    """What plant.measure() takes of every case at the period's start t: N(t) into NT (_normal's
    expression; ``sine`` the batch's when it shares N's frequency) and dv/dt into ACC (_ep07_rhs_s's, with
    N given), in one vectorised loop through the seated tables (seated here, at this very state), a case
    outside a segment looked up as before: the same bits as the one-case kernel's measure."""
    nc = X.shape[1]
    fdx, rdx = P[E_FDX, 0], P[E_RDX, 0]
    fl, rl = fv.shape[0] - 2, rv.shape[0] - 2
    ck_any = _b_seat_all(X, P, fv, rv, fdx, rdx, fl, rl, TC)
    for c in range(nc):
        s_c = sine if uniform else math.sin(2.0 * math.pi * P[E_FN, c] * t)
        NT[c] = P[E_N0, c] * (1.0 + P[E_OSC, c] * s_c)
    misses = _b_accel_loop(X, U, P, NT, ACC, TC, MISS, True, fv, rv, fdx, rdx, fl, rl) if ck_any else \
        _b_accel_loop(X, U, P, NT, ACC, TC, MISS, False, fv, rv, fdx, rdx, fl, rl)
    if misses:
        for c in range(nc):
            if MISS[c]:
                t_f, f_f, _ok = _b_looked_up(fv, rv, fdx, rdx, fl, rl, X[0, c], X[1, c])
                ACC[c] = _b_rhs(X[0, c], X[1, c], X[2, c], U[c], NT[c], P[E_R, c], P[E_J, c], P[E_M, c],
                                P[E_LAG, c], P[E_GAIN, c], P[E_MU, c], P[E_SMAX, c], P[E_CK, c], P[E_SREG, c], t_f,
                                f_f, True)[1]


@_njit_vec_inline
def _b_accel_loop(X, U, P, NT, ACC, TC, MISS, ck_on, fv, rv, fdx, rdx, fl, rl):
    """The loop of _b_measured_accel (vectorised); returns how many cases left their segments."""
    misses = 0
    for c in range(X.shape[1]):
        w, v = X[0, c], X[1, c]
        t_f, f_f, ok = _b_seated(TC, c, w, v, fdx, rdx)
        ACC[c] = _b_rhs(w, v, X[2, c], U[c], NT[c], P[E_R, c], P[E_J, c], P[E_M, c], P[E_LAG, c], P[E_GAIN, c],
                        P[E_MU, c], P[E_SMAX, c], P[E_CK, c], P[E_SREG, c], t_f, f_f, ck_on)[1]
        m = 0 if ok else 1
        MISS[c] = m
        misses += m
    return misses


# -- the batch's estimation stage and law across the cases (structure of arrays) ------------------------
# Per period and case the Kalman stage and the adaptive law run as loops over the cases with every state
# and parameter as a row over the cases (W: field x case): the branches of their regular path
# (filter running, inputs inside the limits, gates, saturation, first sample in band) as selects, the
# arithmetic _est_step's and _law_step's operation for operation. A case whose period leaves the regular path
# (the filter (re)starting, an input outside its limits or not finite, a restart, the braking taper or lock
# protection, a divisor 0 where the scalar code would raise) keeps its state in that loop and runs the scalar
# function on it afterwards: the same bits either way (tests/unit/test_kernel_batch.py). Per case the chain of
# ~30 dependent divisions was the period's latency; across the cases the loop's iterations are independent.
#
# The rows of W, the batch's work matrix (row x case) that _v_est and _v_law read and write (one array: a loop
# over the cases through several arrays did not vectorise, "too many memory checks needed"): the estimator's
# state and parameters, the law's state and parameters, and per case the readings (omega, v, dv/dt, torque),
# whether it runs this period (1.0/0.0), whether _v_est/_v_law took it (1.0/0.0), T_z, the law's filter decay
# and its velocity filter's factor
R_EP = X_COUNT
R_LS = R_EP + Q_COUNT
R_LP = R_LS + S_COUNT
(I_OM, I_VM, I_AM, I_TQ, I_GO, I_EREG, I_LREG, I_TZ, I_DECAY, I_VFC, W_ROWS) = range(R_LP + L_COUNT, R_LP + L_COUNT + 11)
# W holds the cases in blocks of _NC, row r of case c at _wx(r, c): with a row length known when compiling, the
# loops' accesses are a constant distance apart and vectorise without run-time alias checks
_NC = 16
_WBLOCK = W_ROWS * _NC
LANES = _NC  # a batch of n cases costs what one of n rounded up to a multiple of LANES does (engine.task_sizes)


if compiled.AVAILABLE:
    @_njit_inline
    def _block(w):
        """A block of W (_WBLOCK numbers, C-contiguous) as a W_ROWS x _NC array whose shape the compiler knows."""
        return numba.carray(_data_pointer(w), (W_ROWS, _NC))
else:  # pragma: no cover - without numba nothing here is called
    def _block(w):
        return w.reshape(W_ROWS, _NC)


@_njit_inline
def _wx(row, c):
    """Where W holds row ``row`` of case c."""
    return (c // _NC) * _WBLOCK + row * _NC + c % _NC


@_njit_vec_inline
def _v_res0(c, a, b, v):
    """_res0 with its branch as a select (the same operations)."""
    drag = v * (a + b * abs(v))
    return drag + math.copysign(c, v) if (c != 0.0) & (v != 0.0) else drag


@_njit_vec_inline
def _v_upd(on, gate, w, vv, f, p11, p12, p13, p22, p23, p33, rej, rejected, innovation, h1, h2, h3, r_var):
    """_est_update on values (``on`` False: the channel is not used, nothing changes); the new values and
    whether the scalar one would divide by 0 (s = 0 on an update it makes)."""
    ph1 = p11 * h1 + p12 * h2 + p13 * h3
    ph2 = p12 * h1 + p22 * h2 + p23 * h3
    ph3 = p13 * h1 + p23 * h2 + p33 * h3
    s = h1 * ph1 + h2 * ph2 + h3 * ph3 + r_var
    gated = (gate > 0.0) & (innovation * innovation > gate * gate * s) & (rej < 25.0)  # kalman.GATE_RELEASE
    keep = gated | (not on)
    k1, k2, k3 = ph1 / s, ph2 / s, ph3 / s
    return (w if keep else w + k1 * innovation, vv if keep else vv + k2 * innovation,
            f if keep else f + k3 * innovation, p11 if keep else p11 - k1 * ph1, p12 if keep else p12 - k1 * ph2,
            p13 if keep else p13 - k1 * ph3, p22 if keep else p22 - k2 * ph2, p23 if keep else p23 - k2 * ph3,
            p33 if keep else p33 - k3 * ph3, rej if not on else (rej + 1.0 if gated else 0.0),
            rejected + 1.0 if on & gated else rejected, (not keep) & (s == 0.0))


@_njit_vec
def _v_est(block, dt_s):
    """_est_step (Kalman, running) of the block's cases c with W[I_GO, c] set, on their readings and torque in W,
    in one loop over the cases; W[I_EREG, c] whether case c took the regular path (its state then updated here)
    or must run the scalar _est_step (its state left as it was)."""
    W = _block(block)
    for c in range(_NC):
        omega, v, accel, torque_nm = W[I_OM, c], W[I_VM, c], W[I_AM, c], W[I_TQ, c]
        r, j, mass, bt, af, bf, cf = W[R_EP + Q_R, c], W[R_EP + Q_J, c], W[R_EP + Q_M, c], W[R_EP + Q_BT, c], W[R_EP + Q_AF, c], \
            W[R_EP + Q_BF, c], W[R_EP + Q_CF, c]
        rw, rv, ra, tn, fd, vd = W[R_EP + Q_RW, c], W[R_EP + Q_RV, c], W[R_EP + Q_RA, c], W[R_EP + Q_TN, c], W[R_EP + Q_FD, c], W[R_EP + Q_VD, c]
        delay, gate, vmin, vmax = W[R_EP + Q_DELAY, c], W[R_EP + Q_GATE, c], W[R_EP + Q_VMIN, c], W[R_EP + Q_VMAX, c]
        ok = math.isfinite(omega) & math.isfinite(v) & math.isfinite(torque_nm) & math.isfinite(dt_s) & \
            (dt_s > 0.0) & (vmin < abs(v)) & (abs(v) < vmax) & (W[X_RUN, c] != 0.0)
        # _est_predict
        h = dt_s
        tprev = W[X_TPREV, c]
        t_in = 0.5 * (torque_nm + tprev) if math.isfinite(tprev) else torque_nm
        w0, v0, f = W[X_W, c], W[X_VV, c], W[X_F, c]
        w = w0 + h * (t_in - r * f - bt * w0) / j
        vv = v0 + h * (f - _v_res0(cf, af, bf, v0)) / mass
        f11 = 1.0 - h * bt / j
        f13 = -h * r / j
        f22 = 1.0 - h * (af + 2.0 * bf * abs(v0)) / mass
        f23 = h / mass
        p11, p12, p13 = W[X_P11, c], W[X_P12, c], W[X_P13, c]
        p22, p23, p33 = W[X_P22, c], W[X_P23, c], W[X_P33, c]
        a11 = f11 * p11 + f13 * p13
        a12 = f11 * p12 + f13 * p23
        a13 = f11 * p13 + f13 * p33
        b22 = f22 * p22 + f23 * p23
        b23 = f22 * p23 + f23 * p33
        q_w = h * tn / j
        n11 = a11 * f11 + a13 * f13 + q_w * q_w
        n12 = a12 * f22 + a13 * f23
        n13 = a13
        n22 = b22 * f22 + b23 * f23 + vd ** 2 * h
        n23 = b23
        n33 = p33 + fd ** 2 * h
        # _est_correct
        rejected = W[X_REJECTED, c]
        w, vv, f, n11, n12, n13, n22, n23, n33, rej0, rejected, z0 = _v_upd(
            True, gate, w, vv, f, n11, n12, n13, n22, n23, n33, W[X_REJ0, c], rejected, omega - w, 1.0, 0.0, 0.0,
            rw ** 2)
        d = -(af + 2.0 * bf * abs(vv)) / mass
        delayed = delay > 0.0
        predicted = vv - delay * (f - _v_res0(cf, af, bf, vv)) / mass
        w, vv, f, n11, n12, n13, n22, n23, n33, rej1, rejected, z1 = _v_upd(
            True, gate, w, vv, f, n11, n12, n13, n22, n23, n33, W[X_REJ1, c], rejected,
            v - predicted if delayed else v - vv, 0.0, 1.0 - delay * d if delayed else 1.0,
            -delay / mass if delayed else 0.0, rv ** 2)
        on = (ra > 0.0) & math.isfinite(accel)
        predicted = (f - _v_res0(cf, af, bf, vv)) / mass
        w, vv, f, n11, n12, n13, n22, n23, n33, rej2, rejected, z2 = _v_upd(
            on, gate, w, vv, f, n11, n12, n13, n22, n23, n33, W[X_REJ2, c], rejected, accel - predicted, 0.0, d,
            1.0 / mass, ra ** 2)
        # _est_healthy, _est_outputs and their finiteness
        healthy = math.isfinite(w) & math.isfinite(vv) & math.isfinite(f) & math.isfinite(n11) & \
            math.isfinite(n12) & math.isfinite(n13) & math.isfinite(n22) & math.isfinite(n23) & \
            math.isfinite(n33) & (n11 > 0.0) & (n22 > 0.0) & (n33 > 0.0) & (abs(vv) > 0.5 * vmin)
        w_rate = (torque_nm - r * f - bt * w) / j
        v_rate = (f - _v_res0(cf, af, bf, vv)) / mass
        s = (w * r - vv) / vv
        s_rate = (r * w_rate - (1.0 + s) * v_rate) / vv
        reg = (W[I_GO, c] != 0.0) & ok & healthy & math.isfinite(s_rate) & math.isfinite(v_rate) & (not (z0 | z1 | z2))
        W[I_EREG, c] = 1.0 if reg else 0.0
        W[X_W, c] = w if reg else w0
        W[X_VV, c] = vv if reg else v0
        W[X_F, c] = f if reg else W[X_F, c]
        W[X_P11, c] = n11 if reg else p11
        W[X_P12, c] = n12 if reg else p12
        W[X_P13, c] = n13 if reg else p13
        W[X_P22, c] = n22 if reg else p22
        W[X_P23, c] = n23 if reg else p23
        W[X_P33, c] = n33 if reg else p33
        W[X_REJ0, c] = rej0 if reg else W[X_REJ0, c]
        W[X_REJ1, c] = rej1 if reg else W[X_REJ1, c]
        W[X_REJ2, c] = rej2 if reg else W[X_REJ2, c]
        W[X_REJECTED, c] = rejected if reg else W[X_REJECTED, c]
        W[X_STATUS, c] = 1.0 if reg else W[X_STATUS, c]
        W[X_TPREV, c] = torque_nm if reg else tprev
        W[X_OMEGA, c] = w if reg else W[X_OMEGA, c]
        W[X_V, c] = vv if reg else W[X_V, c]
        W[X_FOUT, c] = f if reg else W[X_FOUT, c]
        W[X_ACC, c] = v_rate if reg else W[X_ACC, c]
        W[X_SLIP, c] = s if reg else W[X_SLIP, c]
        W[X_SRATE, c] = s_rate if reg else W[X_SRATE, c]


@_njit_vec
def _v_law(tracking, loop, block, s_d, s_d_rate, dt_s):
    """_law_step of the adaptive laws (outer loop ``tracking``, torque loop ``loop``) of the block's cases c with
    W[I_GO, c] set, their inputs the estimation stage's outputs, the torque reading and the wheel-speed reading
    the braking safety watches, all in W, in one loop over the cases; W[I_VFC, c] the velocity filter's
    1 - exp(-2 pi f dt). W[I_LREG, c] whether case c took the regular path (its state updated here, T_z in
    W[I_TZ, c]) or must run the scalar _law_step (its state left as it was)."""
    nan = math.nan
    W = _block(block)
    for c in range(_NC):
        omega, v, accel, torque_nm, omega_w = W[X_OMEGA, c], W[X_V, c], W[X_ACC, c], W[I_TQ, c], W[I_OM, c]
        r, j, m = W[R_LP + L_R, c], W[R_LP + L_J, c], W[R_LP + L_M, c]
        vmin, vmax = W[R_LP + L_VMIN, c], W[R_LP + L_VMAX, c]
        # the guard: inputs finite, the speed inside (v_min, v_max)
        speed = abs(v)
        ok = math.isfinite(omega) & math.isfinite(v) & math.isfinite(torque_nm) & math.isfinite(s_d) & \
            math.isfinite(dt_s) & math.isfinite(accel) & math.isfinite(s_d_rate) & (dt_s > 0.0) & \
            (speed > vmin) & (speed < vmax)
        direction = (1.0 if v > 0.0 else -1.0) if v != 0.0 else W[R_LS + S_DIR, c]
        # _track_adaptive
        in_band = W[R_LS + S_INBAND, c]
        vf_old = W[R_LS + S_VF, c]
        vf = v if (in_band == 0.0) | (not math.isfinite(vf_old)) else vf_old + W[I_VFC, c] * (v - vf_old)
        filtered = W[R_LP + L_VFHZ, c] > 0.0
        vu = vf if filtered else v
        s = (omega * r - vu) / vu
        mu_max, s_max = W[R_LP + L_MU, c], W[R_LP + L_SMAX, c]
        a = abs(s)
        mu0 = 2.0 * mu_max * s_max * a / (s_max * s_max + a * a)  # _mu59 with kappa = 2
        mu0 = mu0 if s >= 0.0 else -mu0
        th0, th1, th2 = W[R_LS + S_TH0, c], W[R_LS + S_TH1, c], W[R_LS + S_TH2, c]
        if tracking == 0:  # SlipTracking.outer, xi_f of (13)
            e = s - s_d
            inv_v = 1.0 / vu
            xi0 = -inv_v * (r * r / j + (s + 1.0) / m) * W[R_LP + L_N0, c] * mu0
            xi1 = -r / j * inv_v * (W[R_LP + L_BT, c] * omega)
            xi2 = (s + 1.0) / m * inv_v * _v_res0(W[R_LP + L_CF, c], W[R_LP + L_AF, c], W[R_LP + L_BF, c], vu)
            f_hat = th0 * xi0 + th1 * xi1 + th2 * xi2
            jv_r = j * vu / r
            t_nd = jv_r * (-f_hat + s_d_rate - W[R_LP + L_K, c] * e)
            alpha = -e / jv_r
            nonzero = (vu != 0.0) & (jv_r != 0.0)
        else:  # SlipVelocityTracking.outer, xi_f of (48)
            e = (omega * r - vu) - s_d * vu
            xi0 = (-r * r / j - 1.0 / m) * W[R_LP + L_N0, c] * mu0
            xi1 = -r / j * (W[R_LP + L_BT, c] * omega)
            xi2 = _v_res0(W[R_LP + L_CF, c], W[R_LP + L_AF, c], W[R_LP + L_BF, c], vu) / m
            f_hat = th0 * xi0 + th1 * xi1 + th2 * xi2
            v_sd_rate = s_d_rate * vu + s_d * accel
            j_r = j / r
            t_nd = j_r * (-f_hat + v_sd_rate - W[R_LP + L_K, c] * e)
            alpha = -e / j_r
            nonzero = (vu != 0.0) & (j_r != 0.0)
        y = W[R_LS + S_Y, c]
        if loop != 0:
            y = t_nd if in_band == 0.0 else y
        a0, a1 = W[R_LS + S_A0, c], W[R_LS + S_A1, c]
        xa0 = xa1 = nan
        if loop == 0:  # TorqueInput
            raw = t_nd
            e_t = torque_nm - t_nd
        elif loop == 1:  # KnownLag, (20)/(51)
            e_t = torque_nm - t_nd
            t_nd_rate = W[R_LP + L_BD, c] * (t_nd - y)
            raw = W[R_LP + L_TAU0, c] / W[R_LP + L_GAMMA0, c] * (t_nd_rate + torque_nm / W[R_LP + L_TAU0, c] - W[R_LP + L_KT, c] * e_t
                                                         + alpha)
        elif loop == 2:  # AdaptiveLag, (29), (30)/(53)
            e_t = torque_nm - t_nd
            xa0, xa1 = -(W[R_LP + L_BD, c] * (t_nd - y)), -W[R_LP + L_P1, c] * torque_nm
            raw = (-(a0 * xa0 + a1 * xa1) - W[R_LP + L_KT, c] * e_t + alpha) / W[R_LP + L_P2, c]
        else:  # CommandFilter, (34)-(37)/(55)
            z = y
            e_t = torque_nm - z
            xa0, xa1 = W[R_LP + L_BETA, c] * (z - t_nd), -W[R_LP + L_P1, c] * torque_nm
            raw = (-(a0 * xa0 + a1 * xa1) - W[R_LP + L_KFT, c] * e_t + alpha) / W[R_LP + L_P2, c]
        # the clip and the braking taper's regular case (it hands the command on)
        t_max = W[R_LP + L_TMAX, c]
        high, low = raw > t_max, raw < -t_max
        t_z = t_max if high else (-t_max if low else raw)
        saturated = high | low
        handover = W[R_LP + L_HANDOVER, c]
        untapered = (s_d >= 0.0) | (handover <= vmin) | (speed >= handover)
        # _adapt_adaptive
        q = e_t / W[R_LP + L_TSCALE, c]
        q2 = q ** 2
        overflow = math.isinf(q2) & math.isfinite(q)
        leak = W[R_LP + L_SIGMA, c] * math.sqrt(e * e + q2)
        ratio = vu / W[R_LP + L_VREF, c]
        scale = ratio * ratio if (tracking == 0) & (W[R_LP + L_VREF, c] > 0.0) else 1.0
        rate = dt_s * scale
        n0 = th0 + rate * W[R_LP + L_G0, c] * (e * xi0 - leak * th0)
        n1 = th1 + rate * W[R_LP + L_G1, c] * (e * xi1 - leak * th1)
        n2 = th2 + rate * W[R_LP + L_G2, c] * (e * xi2 - leak * th2)
        th0 = th0 if saturated else n0
        th1 = th1 if saturated else n1
        th2 = th2 if saturated else n2
        if loop >= 2:
            n0 = a0 + dt_s * W[R_LP + L_U0, c] * (e_t * xa0 - leak * a0)
            n1 = a1 + dt_s * W[R_LP + L_U1, c] * (e_t * xa1 - leak * a1)
            a0 = a0 if saturated else n0
            a1 = a1 if saturated else n1
        if loop != 0:
            y = t_nd + (y - t_nd) * W[I_DECAY, c]
        finite = math.isfinite(th0) & math.isfinite(th1) & math.isfinite(th2) & math.isfinite(a0) & math.isfinite(a1)
        # _brake_safety: the rate of the watched reading, and its regular case (no lock protection to apply)
        rate_w = W[R_LS + S_ORATE, c]
        prev = W[R_LS + S_OPREV, c]
        seen = math.isfinite(omega_w)
        raw_rate = (omega_w - prev) / dt_s
        if seen & math.isfinite(prev):
            rate_w = raw_rate if not math.isfinite(rate_w) else rate_w + (raw_rate - rate_w) * min(1.0, dt_s / 0.005)
        unlocked = (W[R_LP + L_LOCK, c] <= 0.0) | (not seen) | (v == 0.0) | (s_d >= 0.0)
        reg = (W[I_GO, c] != 0.0) & ok & nonzero & math.isfinite(raw) & untapered & (saturated | (not overflow)) & finite & \
            unlocked
        W[I_LREG, c] = 1.0 if reg else 0.0
        W[I_TZ, c] = t_z
        W[R_LS + S_DT, c] = dt_s if reg else W[R_LS + S_DT, c]
        W[R_LS + S_TQ, c] = torque_nm if reg else W[R_LS + S_TQ, c]
        W[R_LS + S_DIR, c] = direction if reg else W[R_LS + S_DIR, c]
        W[R_LS + S_VF, c] = vf if reg & filtered else vf_old
        W[R_LS + S_S, c] = s if reg else W[R_LS + S_S, c]
        W[R_LS + S_SD, c] = s_d if reg else W[R_LS + S_SD, c]
        W[R_LS + S_ERR, c] = e if reg else W[R_LS + S_ERR, c]
        W[R_LS + S_TND, c] = t_nd if reg else W[R_LS + S_TND, c]
        W[R_LS + S_TERR, c] = e_t if reg else W[R_LS + S_TERR, c]
        W[R_LS + S_XI0, c] = xi0 if reg else W[R_LS + S_XI0, c]
        W[R_LS + S_XI1, c] = xi1 if reg else W[R_LS + S_XI1, c]
        W[R_LS + S_XI2, c] = xi2 if reg else W[R_LS + S_XI2, c]
        W[R_LS + S_Y, c] = y if reg else W[R_LS + S_Y, c]
        W[R_LS + S_TH0, c] = th0 if reg else W[R_LS + S_TH0, c]
        W[R_LS + S_TH1, c] = th1 if reg else W[R_LS + S_TH1, c]
        W[R_LS + S_TH2, c] = th2 if reg else W[R_LS + S_TH2, c]
        W[R_LS + S_A0, c] = a0 if reg else W[R_LS + S_A0, c]
        W[R_LS + S_A1, c] = a1 if reg else W[R_LS + S_A1, c]
        W[R_LS + S_INBAND, c] = 1.0 if reg else in_band
        W[R_LS + S_CMD, c] = t_z if reg else W[R_LS + S_CMD, c]
        W[R_LS + S_OUT, c] = t_z if reg else W[R_LS + S_OUT, c]
        W[R_LS + S_STATUS, c] = (_SAT if saturated else _TRACK) if reg else W[R_LS + S_STATUS, c]
        W[R_LS + S_HANDOVER, c] = nan if reg else W[R_LS + S_HANDOVER, c]
        W[R_LS + S_LOCK, c] = 0.0 if reg else W[R_LS + S_LOCK, c]
        W[R_LS + S_OPREV, c] = (omega_w if seen else nan) if reg else prev
        W[R_LS + S_ORATE, c] = (rate_w if seen else nan) if reg else W[R_LS + S_ORATE, c]


# _control inlined into the batch's loop (a call passes its seven arrays as ~50 words): 0.78-0.84 -> 0.71-0.75 us a
# case and period (A/B, 3 pairs); the one-case kernel keeps the call (compile time)
_control_inline = _njit_inline(_control.py_func) if compiled.AVAILABLE else _control


@_njit
def _batch_control(k, blocks, W, X, TS, CMD, CURVE, P, idx, t, EP, LP, TRU, es_row, ls_row, sample, tracking, loop,
                   s_d, s_d_rate, dt, sup_state, out_k, out_err, active, frozen, full, sel, colbuf):
    """closed_loop_batch's period after the readings (case c with W[_wx(I_GO, c)] set; readings in W, truth in TRU):
    the Kalman stage and the adaptive law across the cases (_v_est, _v_law), the scalar _est_step/_law_step
    for a case off their regular path, then _control's trace column and the runner's handling of T_z."""
    nan = math.nan
    nc = X.shape[1]
    for b in range(0, W.shape[0], _WBLOCK):
        _v_est(W[b:b + _WBLOCK], dt)
    for c in range(nc):
        if W[_wx(I_GO, c)] != 0.0 and W[_wx(I_EREG, c)] == 0.0:
            for i in range(X_COUNT):
                es_row[i] = W[_wx(i, c)]
            _est_step(False, EP[c], es_row, W[_wx(I_OM, c)], W[_wx(I_VM, c)], W[_wx(I_AM, c)], W[_wx(I_TQ, c)], dt)
            for i in range(X_COUNT):
                W[_wx(i, c)] = es_row[i]
    for b in range(0, W.shape[0], _WBLOCK):
        _v_law(tracking, loop, W[b:b + _WBLOCK], s_d, s_d_rate, dt)
    for c in range(nc):
        if W[_wx(I_GO, c)] != 0.0 and W[_wx(I_LREG, c)] == 0.0:
            for i in range(S_COUNT):
                ls_row[i] = W[_wx(R_LS + i, c)]
            W[_wx(I_TZ, c)] = _law_step(1, tracking, loop, LP[c], ls_row, W[_wx(X_OMEGA, c)], W[_wx(X_V, c)], W[_wx(I_TQ, c)], s_d, dt,
                                   W[_wx(X_ACC, c)], s_d_rate, sample, W[_wx(I_DECAY, c)], W[_wx(I_OM, c)])
            for i in range(S_COUNT):
                W[_wx(R_LS + i, c)] = ls_row[i]
    for c in range(nc):
        if W[_wx(I_GO, c)] == 0.0:
            continue
        t_z = W[_wx(I_TZ, c)]
        omega_m, v_m = W[_wx(I_OM, c)], W[_wx(I_VM, c)]
        col = blocks[c, k] if full else colbuf
        fs = W[_wx(R_LS + S_Y, c)] if loop != 0 else nan
        slip_measured = (omega_m * LP[c, L_R] - v_m) / v_m if v_m != 0.0 else nan
        col[0], col[1], col[2], col[3], col[4], col[5], col[6] = TRU[0, c], TRU[1, c], s_d, TRU[2, c], TRU[3, c], t_z, \
            TRU[4, c]
        col[7], col[8], col[9], col[10], col[11], col[12] = W[_wx(R_LS + S_TND, c)], fs, TRU[5, c], TRU[6, c], TRU[7, c], \
            TRU[8, c]
        col[13], col[14], col[15] = W[_wx(R_LS + S_TH0, c)], W[_wx(R_LS + S_TH1, c)], W[_wx(R_LS + S_TH2, c)]
        col[16], col[17] = W[_wx(R_LS + S_A0, c)], W[_wx(R_LS + S_A1, c)]
        status = W[_wx(R_LS + S_STATUS, c)]
        col[18] = 1.0 if status == _TRACK or status == _SAT else 0.0
        col[19], col[20], col[21], col[22], col[23], col[24] = omega_m, v_m, slip_measured, W[_wx(I_AM, c)], W[_wx(I_TQ, c)], \
            s_d_rate
        col[25], col[26], col[27], col[28] = W[_wx(X_OMEGA, c)], W[_wx(X_V, c)], W[_wx(X_SLIP, c)], W[_wx(X_SRATE, c)]
        col[29], col[30] = s_d, sup_state
        if not full:
            for i in range(sel.shape[0]):
                blocks[c, k, i] = colbuf[sel[i]]
        if not math.isfinite(t_z):
            out_k[c], out_err[c] = k, 1
            active[c] = False
            frozen[0, c], frozen[1, c], frozen[2, c], frozen[3, c] = X[0, c], X[1, c], X[2, c], X[3, c]
            TS[c] = t
            continue
        CMD[c] = t_z
        CURVE[c] = idx
        if P[E_LAG, c] == 0.0:
            X[2, c] = P[E_GAIN, c] * t_z

@_njit
def closed_loop_batch(n, blocks, X, TS, CMD, CURVE, P, base, friction, resistance, rc_t, rc_mu, rc_smax, rc_kappa,
                      n_sub, h, normals, uniforms, SP, SS, DLT, DLV, est_kind, EP, ES, law_kind, tracking, loop, LP,
                      LS, uses_accel, sup_state, stop_below, prof_t, prof_s, dt, out_k, out_err, sel, work):
    """closed_loop for a batch of EP07 cases in lock step: case c's plant state is column c of X (its time
    TS[c], all equal at the start; command CMD[c], curve index CURVE[c]), its parameters column c of P
    (ep07_pack's order), its rail curves row c of base/rc_*, its sensors, estimator and law the rows c of
    SP/SS/DLT/DLV, EP/ES, LP/LS, its noise the rows c of ``normals``/``uniforms`` (the numbers its
    generators would give, in order), its traces blocks[c]: the trace fields ``sel`` (indices into
    _control's column, in order; all 31 of them, or fewer to spare the memory traffic of the others). Per case, in out_k/out_err, what closed_loop
    returns. The sensors run case by case in each period (the one-case kernel's functions); the Kalman
    stage and an adaptive law across the cases (_batch_control: _v_est, _v_law, a case off their regular
    path through the one-case functions), otherwise estimation stage, law and trace write case by case
    (_control); the plant's sub-steps for the batch at once (_b_rk4). ``work``: 19 numbers of scratch (float64)."""
    nc = X.shape[1]
    blocks, P, base, rc_mu, rc_smax, rc_kappa = _untracked(blocks), _untracked(P), _untracked(base), \
        _untracked(rc_mu), _untracked(rc_smax), _untracked(rc_kappa)
    normals, uniforms, SP, SS, DLT, DLV = _untracked(normals), _untracked(uniforms), _untracked(SP), \
        _untracked(SS), _untracked(DLT), _untracked(DLV)
    EP, ES, LP, LS = _untracked(EP), _untracked(ES), _untracked(LP), _untracked(LS)
    friction, resistance = _untracked(friction), _untracked(resistance)
    # the scratch of the scalar law's sample, a case's truth and its plant state: untracked views of ``work``, an
    # argument, so that it outlives them (a local array here was freed after its last use, the views' creation, and
    # the next arrays of its size were allocated over it: at 18 and 19 cases N(t) of the cases from the seventh on)
    sample, truth, xc = _untracked(work[:6]), _untracked(work[6:15]), _untracked(work[15:19])
    NT, NH, NE, ACC = np.empty(nc), np.empty(nc), np.empty(nc), np.empty(nc)
    TC, MISS = np.empty((8, nc)), np.empty(nc, dtype=np.int64)
    decay = np.empty(nc)
    held = np.empty(nc, dtype=np.int64)  # the curve P[:, c] holds
    active = np.ones(nc, dtype=np.bool_)
    frozen = np.empty((4, nc))  # a stopped case's state (the batch integrates on)
    uniform = True
    for c in range(nc):
        decay[c] = math.exp(-(LP[c, L_BETA] if loop == 3 else LP[c, L_BD]) * dt)
        held[c] = int(CURVE[c])
        _set_curve(P[:, c], base[c], rc_mu[c], rc_smax[c], rc_kappa[c], held[c])
        out_k[c], out_err[c] = n, 0
        if P[E_FN, c] != P[E_FN, 0]:
            uniform = False
    adaptive = law_kind == 1
    # the Kalman stage and an adaptive law with eq. (59) at kappa = 2 and no divisor 0 among the parameters run
    # across the cases (_v_est, _v_law: state as field x case); anything else case by case (_control)
    fast = est_kind == 2 and adaptive
    for c in range(nc):
        if LP[c, L_KAPPA] != 2.0 or LP[c, L_SMAX] == 0.0 or LP[c, L_J] == 0.0 or LP[c, L_M] == 0.0 or \
                LP[c, L_R] == 0.0 or LP[c, L_TSCALE] == 0.0 or EP[c, Q_J] == 0.0 or EP[c, Q_M] == 0.0 or \
                (loop == 1 and (LP[c, L_TAU0] == 0.0 or LP[c, L_GAMMA0] == 0.0)) or (loop >= 2 and LP[c, L_P2] == 0.0):
            fast = False
    W = np.zeros(-(-nc // _NC) * _WBLOCK)
    TRU = np.empty((9, nc))
    es_row, ls_row = np.empty(X_COUNT), np.empty(S_COUNT)
    colbuf = np.empty(31)  # a full trace column, when blocks keeps fewer fields (sel)
    full = sel.shape[0] == 31
    for i in range(sel.shape[0]):
        full = full and sel[i] == i
    if fast:
        for c in range(nc):
            for i in range(X_COUNT):
                W[_wx(i, c)] = ES[c, i]
            for i in range(Q_COUNT):
                W[_wx(R_EP + i, c)] = EP[c, i]
            for i in range(S_COUNT):
                W[_wx(R_LS + i, c)] = LS[c, i]
            for i in range(L_COUNT):
                W[_wx(R_LP + i, c)] = LP[c, i]
            W[_wx(I_DECAY, c)] = decay[c]
            W[_wx(I_VFC, c)] = 1.0 - math.exp(-2.0 * math.pi * LP[c, L_VFHZ] * dt)  # _track_adaptive's factor
    left = nc
    t = TS[0]
    for k in range(n):
        idx = _curve_index(rc_t, t) if rc_t.shape[0] > 0 else -1
        s_d, s_d_rate = _profile(prof_t, prof_s, t)
        shared_sine = math.sin(2.0 * math.pi * P[E_FN, 0] * t) if uniform else 0.0
        # N(t) (the sine once for the batch when it shares N's frequency; the measured acceleration's, the
        # truth's and the sub-steps' first) and plant.measure()'s dv/dt of every case (_ep07_rhs with N given)
        _b_measured_accel(X, CMD, P, friction, resistance, uniform, shared_sine, t, NT, ACC, TC, MISS)
        for c in range(nc):
            W[_wx(I_GO, c)] = 0.0
            if not active[c]:
                continue
            pv = P[:, c]
            normal = NT[c]
            xc[0], xc[1], xc[2], xc[3] = X[0, c], X[1, c], X[2, c], X[3, c]
            accel = ACC[c]
            omega_m, v_m, accel_m = _measure(normals[c], uniforms[c], SP[c], SS[c], DLT[c], DLV[c], t, xc[0], xc[1],
                                             accel)
            omega, v = xc[0], xc[1]
            sreg = pv[E_SREG]
            den = v if abs(v) >= sreg else math.copysign(sreg, v)
            s_true = (omega * pv[E_R] - v) / den
            if idx != held[c]:
                _set_curve(pv, base[c], rc_mu[c], rc_smax[c], rc_kappa[c], idx)
                held[c] = idx
            factor = (7.5 / (3.6 * abs(v) + 44.0) + 0.161) / _CK_AT_REST if pv[E_CK] != 0.0 else 1.0
            mu = _mu59(pv[E_MU], pv[E_SMAX], pv[E_KAPPA], s_true) * factor
            if stop_below == stop_below and abs(v) < stop_below:
                out_k[c] = k
                active[c] = False
                left -= 1
                frozen[0, c], frozen[1, c], frozen[2, c], frozen[3, c] = xc[0], xc[1], xc[2], xc[3]
                TS[c] = t
                continue
            truth[0], truth[1], truth[2], truth[3], truth[4] = t, s_true, v, omega, xc[2]
            truth[5], truth[6], truth[7], truth[8] = mu * normal, pv[E_MU] * factor * normal, normal, xc[3]
            if fast:  # the estimation stage, law and trace below, across the cases
                W[_wx(I_GO, c)] = 1.0
                W[_wx(I_OM, c)], W[_wx(I_VM, c)], W[_wx(I_AM, c)], W[_wx(I_TQ, c)] = omega_m, v_m, accel_m, xc[2]
                for i in range(9):
                    TRU[i, c] = truth[i]
                continue
            t_z = _control_inline(blocks[c, k] if full else colbuf, truth, omega_m, v_m, accel_m, xc[2], s_d, s_d_rate,
                                  dt, est_kind, EP[c], ES[c], adaptive, tracking, loop, LP[c], LS[c], uses_accel,
                                  sup_state, LP[c, L_R], sample, decay[c])
            if not full:
                for i in range(sel.shape[0]):
                    blocks[c, k, i] = colbuf[sel[i]]
            if not math.isfinite(t_z):
                out_k[c], out_err[c] = k, 1
                active[c] = False
                left -= 1
                frozen[0, c], frozen[1, c], frozen[2, c], frozen[3, c] = xc[0], xc[1], xc[2], xc[3]
                TS[c] = t
                continue
            CMD[c] = t_z
            CURVE[c] = idx
            if pv[E_LAG] == 0.0:
                X[2, c] = pv[E_GAIN] * t_z
        if fast:
            _batch_control(k, blocks, W, X, TS, CMD, CURVE, P, idx, t, EP, LP, TRU, es_row, ls_row, sample, tracking,
                           loop, s_d, s_d_rate, dt, sup_state, out_k, out_err, active, frozen, full, sel, colbuf)
            left = 0
            for c in range(nc):
                left += 1 if active[c] else 0
        if left == 0:
            break
        _b_rk4(X, CMD, t, h, n_sub, P, friction, resistance, uniform, NT, NH, NE, TC, MISS)
        t = t + dt
    for c in range(nc):
        if active[c]:
            TS[c] = t
        else:
            X[0, c], X[1, c], X[2, c], X[3, c] = frozen[0, c], frozen[1, c], frozen[2, c], frozen[3, c]
    if fast:
        for c in range(nc):
            for i in range(X_COUNT):
                ES[c, i] = W[_wx(i, c)]
            for i in range(S_COUNT):
                LS[c, i] = W[_wx(R_LS + i, c)]


if compiled.AVAILABLE:
    numba.config.CACHE_DIR = _CACHE_DIR  # every compiled function above has its cache locator now


# -- the Python side: what is covered, packing the objects' state in, and back out ------------------
def coverage(plant, law, estimator=None, supervisor=None) -> str | None:
    """None when the kernel covers this run (then ``run_closed_loop`` uses it), else the reason it
    does not (then the readable loop runs)."""
    from railslip_control.estimation.kalman import AxleEstimator
    from railslip_control.laws import theorems
    from railslip_control.laws.pi_slip import SlipPI
    from railslip_control.models.adhesion import AdhesionCurve59
    from railslip_control.supervision.readhesion import ReadhesionSupervisor
    from railslip_sim.plants.ep07_bogie import EP07Bogie
    from railslip_sim.plants.pmsm_rig import PMSMRig

    if not compiled.enabled():
        return compiled.REASON if not compiled.AVAILABLE else "RAILSLIP_COMPILED=0"
    if type(plant) not in (EP07Bogie, PMSMRig):
        return f"plant {type(plant).__name__} (the kernel has the EP07 bogie and the PMSM rig)"
    if plant.use_compiled is False or plant.integrator != "rk4":
        return "the plant is set to integrate in pure Python"
    if plant._pack() is None or not all(type(c.curve) is AdhesionCurve59
                                        for c in getattr(plant.params, "rail_changes", ())):
        return "plant tables, adhesion curves or a speed dependence of a kind the kernel does not know"
    if type(law) not in (*theorems.ADAPTIVE_LAWS.values(), SlipPI):
        name = getattr(law, "name", type(law).__name__)
        return f"law {name} (the kernel has Theorems 1-6, the torque-input variants and pi_slip)"
    gains = getattr(law, "gains", None)
    if any(getattr(gains, name, 0.0) > 0.0 for name in ("harmonic_hz", "command_lowpass_hz", "k_reference_speed_m_s",
                                                        "command_filter_pair_rad_s")):
        return ("c_mu's harmonic, the command low-pass, the speed-scheduled K or the second-order command filter is on "
                "(gains.harmonic_hz, gains.command_lowpass_hz, gains.k_reference_speed_m_s, "
                "gains.command_filter_pair_rad_s)")
    if law.limits.command_play_nm > 0.0:
        return "the command play is on (limits.command_play_nm)"
    if type(law.model.adhesion) is not AdhesionCurve59:
        return f"the law's adhesion model is {type(law.model.adhesion).__name__}, not eq. (59)"
    if law.command_window is not None:
        return "a command window is set on the law"
    if estimator is not None and type(estimator) is not AxleEstimator:
        return f"estimator {type(estimator).__name__}"
    unknown = _unknown_settings(plant, law, estimator)
    if unknown:
        return f"settings the kernel does not know: {', '.join(unknown)}"
    if supervisor is not None and (type(supervisor) is not ReadhesionSupervisor or supervisor.settings.enabled
                                   or supervisor.peak_seeker is not None):
        return "the re-adhesion supervisor or the peak seeker is on"
    return None


# the settings whose every field the kernel reads (or requires at 0: the harmonic, the command low-pass and
# the speed-scheduled K of issue 13, checked in coverage()): a field added to one of
# these classes sends the run to the readable loop (named in the reason) until the kernel learns it
_KNOWN_FIELDS = {
    "Gains": ("k", "k_t", "k_ft", "gamma", "upsilon", "sigma", "beta", "derivative_filter_rad_s",
              "torque_error_scale_nm", "adaptation_reference_speed_m_s", "velocity_filter_hz", "filter_rate_margin",
              "command_lowpass_hz", "command_filter_pair_rad_s", "command_filter_damping", "k_reference_speed_m_s",
              "harmonic_hz", "gamma_harmonic",
              "harmonic_phase_lead_rad", "tau0_s", "gamma0"),
    "PIGains": ("kp_nm", "ki_nm_s", "feedforward_nm"),
    "Limits": ("torque_max_nm", "v_min_m_s", "v_max_m_s", "guard_torque_nm", "torque_ramp_nm_s",
               "handover_speed_m_s", "holding_torque_nm", "lock_slip", "command_play_nm",
               "command_play_noise_gain", "drive_lag_s", "lock_adhesion_fraction", "brake_envelope"),
    "NominalModel": ("wheel_radius_m", "wheel_inertia_kg_m2", "mass_kg", "normal_force_n", "adhesion",
                     "friction_coeff_nm_s_rad", "resistance_linear_n_s_m", "resistance_quadratic_n_s2_m2",
                     "resistance_constant_n"),
    "EstimatorSettings": ("type", "wheel_speed_noise_rad_s", "velocity_noise_m_s", "accel_noise_m_s2",
                          "torque_noise_nm", "adhesion_force_drift_n", "velocity_drift_m_s", "velocity_delay_s",
                          "gate_sigma",
                          # read only by OscillatorAxleEstimator, which the kernel does not take
                          "oscillation_hz", "oscillation_drift_n", "innovation_window_s", "drift_boost_max",
                          "start_boost", "start_boost_s", "wheel_speed_noise_relative", "velocity_noise_relative",
                          "oscillation_boost_power"),
    "SensorModel": ("velocity_noise_m_s", "velocity_noise_relative", "wheel_speed_noise_rad_s",
                    "wheel_speed_quantum_rad_s", "accel_noise_m_s2", "wheel_speed_noise_relative",
                    "wheel_speed_noise_band_hz", "velocity_noise_band_hz", "encoder_pulses_per_rev", "velocity_delay_s",
                    "outlier_probability", "outlier_relative"),
    "EP07BogieParams": ("mass_kg", "wheel_inertia_kg_m2", "wheel_radius_m", "axle_load_n", "normal_force_oscillation",
                        "normal_force_frequency_hz", "torque_lag_s", "torque_gain", "adhesion", "speed_dependence",
                        "slip_velocity_floor", "slip_velocity_decay_s_m", "rail_changes", "friction", "resistance",
                        "slip_regularisation_m_s", "plant_step_s"),
    "PMSMRigParams": ("pole_pairs", "flux_linkage_wb", "inductance_d_h", "inductance_q_h", "stator_resistance_ohm",
                      "dc_link_v", "current_limit_a", "current_loop_bandwidth_rad_s", "driving_radius_m",
                      "receiving_radius_m", "driving_inertia_kg_m2", "receiving_inertia_kg_m2",
                      "driving_friction_nm_s_rad", "receiving_friction_nm_s_rad", "normal_force_n",
                      "normal_force_oscillation", "normal_force_frequency_hz", "adhesion", "load_mode",
                      "load_torque_nm", "load_gain_nm_s_rad", "load_speed_ref_rad_s", "speed_quantum_rad_s",
                      "current_noise_a", "slip_regularisation_m_s", "plant_step_s"),
}


def _unknown_settings(plant, law, estimator) -> list[str]:
    import dataclasses

    objs = [law.settings, law.limits, law.model, plant.params, getattr(plant, "sensors", None),
            getattr(estimator, "settings", None)]
    out = []
    for obj in objs:
        if obj is None:
            continue
        name = type(obj).__name__
        known = _KNOWN_FIELDS.get(name)
        have = tuple(f.name for f in dataclasses.fields(obj))
        if known is None:
            out.append(name)
        else:
            out.extend(f"{name}.{f}" for f in have if f not in known)
    return out


_LAW_STATE = (("command_nm", S_CMD), ("output_nm", S_OUT), ("s", S_S), ("s_d", S_SD), ("error", S_ERR), ("t_nd", S_TND),
              ("torque_error", S_TERR), ("_handover_nm", S_HANDOVER), ("_direction", S_DIR),
              ("_omega_prev", S_OPREV), ("_omega_rate", S_ORATE), ("_dt_s", S_DT), ("_torque_nm", S_TQ))
_EST_STATE = (("omega_rad_s", X_OMEGA), ("v_m_s", X_V), ("accel_m_s2", X_ACC), ("slip", X_SLIP),
              ("slip_rate_1_s", X_SRATE), ("adhesion_force_n", X_FOUT), ("_torque_prev", X_TPREV), ("w", X_W),
              ("v", X_VV), ("f", X_F), ("p11", X_P11), ("p12", X_P12), ("p13", X_P13), ("p22", X_P22),
              ("p23", X_P23), ("p33", X_P33), ("status", X_STATUS))


def _law_kinds(law):
    """(law kind, tracking, loop) of _law_arrays, without its arrays (batch_key needs only these)."""
    from railslip_control.laws.pi_slip import SlipPI

    if isinstance(law, SlipPI):
        return 0, 0, 0
    loop = {"torque_input": 0, "known_lag": 1, "adaptive_lag": 2, "command_filter": 3}[law.loop.name]
    return 1, 0 if law.tracking.name == "slip" else 1, loop


def _law_arrays(law):
    from railslip_control.laws.pi_slip import SlipPI

    m, lim = law.model, law.limits
    lp = np.zeros(L_COUNT)
    lp[[L_R, L_J, L_M, L_N0]] = m.wheel_radius_m, m.wheel_inertia_kg_m2, m.mass_kg, m.n0
    lp[[L_MU, L_SMAX, L_KAPPA]] = m.adhesion.mu_max, m.adhesion.s_max, m.adhesion.kappa
    lp[[L_BT, L_AF, L_BF, L_CF]] = (m.friction_coeff_nm_s_rad, m.resistance_linear_n_s_m,
                                    m.resistance_quadratic_n_s2_m2, m.resistance_constant_n)
    lp[[L_TMAX, L_VMIN, L_VMAX, L_GUARD, L_RAMP, L_HANDOVER, L_HOLD, L_LOCK, L_DLAG, L_LOCKRHO, L_ENV]] = (
        lim.torque_max_nm, lim.v_min_m_s, lim.v_max_m_s, lim.guard_torque_nm, lim.torque_ramp_nm_s,
        lim.handover_speed_m_s, lim.holding_torque_nm, lim.lock_slip, lim.drive_lag_s, lim.lock_adhesion_fraction,
        float(lim.brake_envelope))
    ls = np.full(S_COUNT, math.nan)
    for name, i in _LAW_STATE:
        ls[i] = getattr(law, name)
    ls[S_STATUS] = float(STATUS.index(law.status))
    ls[S_INBAND], ls[S_LOCK], ls[S_RESTARTS] = float(law._in_band), float(law.lock_release), float(law.restarts)
    if isinstance(law, SlipPI):
        g = law.gains
        lp[[L_KP, L_KI, L_FF]] = g.kp_nm, g.ki_nm_s, g.feedforward_nm
        ls[S_INT], ls[S_PIE] = law.integral, law._e
        return 0, 0, 0, lp, ls
    g = law.gains
    lp[[L_K, L_KT, L_KFT, L_SIGMA, L_BETA, L_BD, L_TSCALE, L_VREF, L_VFHZ, L_TAU0, L_GAMMA0, L_P1, L_P2]] = (
        g.k, g.k_t, g.k_ft, g.sigma, g.beta, g.derivative_filter_rad_s, g.torque_error_scale_nm,
        g.adaptation_reference_speed_m_s, g.velocity_filter_hz, g.tau0_s, g.gamma0, g.p1, g.p2)
    lp[[L_G0, L_G1, L_G2]] = g.gamma
    lp[[L_U0, L_U1]] = g.upsilon
    ls[[S_TH0, S_TH1, S_TH2]] = law.theta
    ls[[S_A0, S_A1]] = law.a
    ls[[S_XI0, S_XI1, S_XI2]] = law.xi_f
    ls[S_VF] = law.velocity_filtered
    kind, tracking, loop = _law_kinds(law)
    if loop:
        ls[S_Y] = law.loop.filter_state
    return kind, tracking, loop, lp, ls


def _law_back(law, ls) -> None:
    from railslip_control.laws.pi_slip import SlipPI

    for name, i in _LAW_STATE:
        setattr(law, name, float(ls[i]))
    law.status = STATUS[int(ls[S_STATUS])]
    law._in_band, law.lock_release = bool(ls[S_INBAND]), bool(ls[S_LOCK])
    law.window_bound = False
    if int(ls[S_RESTARTS]) != law.restarts:
        law.restarts = int(ls[S_RESTARTS])
    if isinstance(law, SlipPI):
        law.integral, law._e = float(ls[S_INT]), float(ls[S_PIE])
        return
    law.theta = [float(x) for x in ls[[S_TH0, S_TH1, S_TH2]]]
    law.a = [float(x) for x in ls[[S_A0, S_A1]]]
    law.xi_f = tuple(float(x) for x in ls[[S_XI0, S_XI1, S_XI2]])
    law.velocity_filtered = float(ls[S_VF])
    law._sample = None
    if law.loop.name != "torque_input":
        (law.loop.filter if law.loop.name == "command_filter" else law.loop.derivative).y = float(ls[S_Y])


def _est_kind(est) -> int:
    """The estimation stage's kind of _est_arrays (0 none, 1 pass-through, 2 Kalman), without its arrays."""
    return 0 if est is None else 1 if est.passthrough else 2


def _est_arrays(est):
    ep = np.zeros(Q_COUNT)
    es = np.full(X_COUNT, math.nan)
    if est is None:
        return 0, ep, es
    m, st = est.model, est.settings
    ep[[Q_R, Q_J, Q_M, Q_BT, Q_AF, Q_BF, Q_CF]] = (
        m.wheel_radius_m, m.wheel_inertia_kg_m2, m.mass_kg, m.friction_coeff_nm_s_rad, m.resistance_linear_n_s_m,
        m.resistance_quadratic_n_s2_m2, m.resistance_constant_n)
    ep[[Q_RW, Q_RV, Q_RA, Q_TN, Q_FD, Q_VD, Q_DELAY, Q_GATE]] = (
        st.wheel_speed_noise_rad_s, st.velocity_noise_m_s, st.accel_noise_m_s2, st.torque_noise_nm,
        st.adhesion_force_drift_n, st.velocity_drift_m_s, st.velocity_delay_s, st.gate_sigma)
    ep[[Q_PRIOR, Q_VMIN, Q_VMAX]] = est.force_prior_n, est.limits.v_min_m_s, est.limits.v_max_m_s
    for name, i in _EST_STATE:
        es[i] = getattr(est, name, math.nan)
    es[X_RUN] = float(est.running)
    es[[X_REJ0, X_REJ1, X_REJ2]] = est._rejects
    es[X_RESETS], es[X_REJECTED] = est.resets, est.rejected
    return _est_kind(est), ep, es


def _est_back(est, es) -> None:
    if est is None:
        return
    for name, i in _EST_STATE:
        if name in ("w", "v", "f", "p11", "p12", "p13", "p22", "p23", "p33") and not hasattr(est, name) \
                and math.isnan(es[i]):
            continue  # the filter never started: the readable one has no such attribute either
        setattr(est, name, float(es[i]))
    est.running = bool(es[X_RUN])
    est._rejects = [int(x) for x in es[[X_REJ0, X_REJ1, X_REJ2]]]
    est.resets, est.rejected = int(es[X_RESETS]), int(es[X_REJECTED])


def _sensor_arrays(chain, n: int):
    m = chain.model
    sp = np.array([m.wheel_speed_noise_rad_s, m.wheel_speed_noise_relative, m.wheel_speed_noise_band_hz,
                   m.encoder_pulses_per_rev, m.wheel_speed_quantum_rad_s, m.velocity_noise_m_s,
                   m.velocity_noise_relative, m.velocity_noise_band_hz, m.velocity_delay_s, m.outlier_probability,
                   m.outlier_relative, m.accel_noise_m_s2], dtype=np.float64)
    line = chain.delay_line
    dl_t = np.empty(len(line) + n + 1)
    dl_v = np.empty(len(line) + n + 1)
    for i, (t, v) in enumerate(line):
        dl_t[i], dl_v[i] = t, v
    ss = np.array([chain.last_t_s, chain.omega_noise.n, chain.v_noise.n, chain.angle_rad, chain.last_omega,
                   chain.last_count, 0.0, len(line), 0.0, 0.0], dtype=np.float64)
    return sp, ss, dl_t, dl_v


def _sensor_back(chain, ss, dl_t, dl_v) -> None:
    chain.last_t_s, chain.omega_noise.n, chain.v_noise.n = float(ss[C_LAST_T]), float(ss[C_WN]), float(ss[C_VN])
    count = float(ss[C_LAST_COUNT])
    chain.angle_rad, chain.last_omega = float(ss[C_ANGLE]), float(ss[C_LAST_W])
    chain.last_count = int(count) if abs(count) < 4503599627370496.0 else count  # sensors._floor's
    head, tail = int(ss[C_HEAD]), int(ss[C_TAIL])
    chain.delay_line = [(float(dl_t[i]), float(dl_v[i])) for i in range(head, tail)]


def run_kernel(plant, law, scenario, block, estimator=None, supervisor=None, progress=None) -> int:
    """The loop of ``run_closed_loop`` compiled, writing ``block`` (TRACE_FIELDS x steps); returns
    the number of steps run. The caller checked :func:`coverage`."""
    from railslip_sim.plants.pmsm_rig import PMSMRig
    from railslip_sim.plants.protocol import substeps

    dt = scenario.control_period_s
    n = block.shape[1]
    p = plant.params
    n_sub, h = substeps(dt, p.plant_step_s)
    est_kind, ep, es = _est_arrays(estimator)
    law_kind, tracking, loop, lp, ls = _law_arrays(law)
    sup_state = supervisor.state_code if supervisor is not None else math.nan
    stop = math.nan if scenario.stop_below_m_s is None else float(scenario.stop_below_m_s)
    prof = scenario.slip_profile.points
    prof_t = np.array([t for t, _ in prof], dtype=np.float64)
    prof_s = np.array([s for _, s in prof], dtype=np.float64)
    common = (est_kind, ep, es, law_kind, tracking, loop, lp, ls, law.uses_acceleration, sup_state, stop, prof_t,
              prof_s, dt, law.model.wheel_radius_m)
    if type(plant) is PMSMRig:
        ps = np.array([*plant.x, plant.t_s, plant.command_nm, *plant.last_currents], dtype=np.float64)
        args = (ps, plant._pack(), float(p.speed_quantum_rad_s), float(p.current_noise_a), n_sub, h, plant.rng)
        k, err = _chunks(rig_closed_loop, block, args, common, progress)
        plant.x = [float(x) for x in ps[:7]]
        plant.t_s, plant.command_nm = float(ps[7]), float(ps[8])
        plant.last_currents = (float(ps[9]), float(ps[10]))
        return _finish(plant, law, estimator, ls, es, block, k, err)
    packed = plant._pack()
    pv = packed[0].copy()
    base = np.array([p.adhesion.mu_max, p.adhesion.s_max, p.adhesion.kappa])
    changes = p.rail_changes
    rc = [np.array([getattr(c, "t_s") if k == "t_s" else getattr(c.curve, k) for c in changes], dtype=np.float64)
          for k in ("t_s", "mu_max", "s_max", "kappa")]
    curve = plant._curve
    idx = -1 if curve is p.adhesion or not any(c.curve is curve for c in changes) else \
        max(i for i, c in enumerate(changes) if c.curve is curve)
    ps = np.array([*plant.x, plant.t_s, plant.command_nm, idx], dtype=np.float64)
    chain = plant.sensor_chain
    sp, ss, dl_t, dl_v = _sensor_arrays(chain, n)
    args = (ps, pv, base, packed[1], packed[2], *rc, n_sub, h, plant.rng, chain.outlier_rng, sp, ss, dl_t, dl_v)
    k, err = _chunks(closed_loop, block, args, common, progress)
    plant.x = [float(x) for x in ps[:4]]
    plant.t_s, plant.command_nm = float(ps[P_T]), float(ps[P_CMD])
    plant._curve = p.adhesion if int(ps[P_CURVE]) < 0 else changes[int(ps[P_CURVE])].curve
    _sensor_back(chain, ss, dl_t, dl_v)
    return _finish(plant, law, estimator, ls, es, block, k, err)


# fewer runs sharing a batch_key run one by one: the batch ran a case at 0.8-0.9 x the one-case kernel's speed
# with 2 cases, 1.3 x with 4, 1.7-1.9 x with 8, 3.3 x with 64 (the shipped Sec. 3 pipeline, tests/bench/bench_sweep.py)
BATCH_MIN = 4


def batch_key(plant, law, scenario, estimator=None, supervisor=None):
    """What runs must share to go through :func:`run_kernel_batch` together (a hashable tuple), or None
    when this run cannot join a batch (then it runs alone: the one-case kernel or the readable loop).
    Joining needs the kernel's coverage, the EP07 bogie with eq. (59) curves of kappa = 2 (the batched
    sub-steps write that case out), no division by zero possible in the plant (slip regularisation,
    s_max, inertia, mass and table steps > 0), and the same loop structure: estimation stage, law kind,
    outer and torque loop, supervisor state, scenario timing, reference, stop, start time, tables and
    rail-change times. Gains, limits, masses, curves, noise settings and seeds may differ per case."""
    from railslip_sim.plants.ep07_bogie import EP07Bogie
    from railslip_sim.plants.protocol import substeps

    if type(plant) is not EP07Bogie or coverage(plant, law, estimator, supervisor) is not None:
        return None
    p = plant.params
    pv, fv, rv = plant._pack()[:3]
    curves = (p.adhesion, *(c.curve for c in p.rail_changes))
    if any(c.kappa != 2.0 or not c.s_max > 0.0 for c in curves) or not (
            pv[E_SREG] > 0.0 and pv[E_J] > 0.0 and pv[E_M] > 0.0 and pv[E_FDX] > 0.0 and pv[E_RDX] > 0.0):
        return None
    est_kind = _est_kind(estimator)
    law_kind, tracking, loop = _law_kinds(law)  # the kinds only: run_kernel_batch builds the arrays
    dt = scenario.control_period_s
    sup = supervisor.state_code if supervisor is not None else math.nan
    return (est_kind, law_kind, tracking, loop, bool(law.uses_acceleration), repr(sup), dt, scenario.duration_s,
            substeps(dt, p.plant_step_s), scenario.slip_profile.points, scenario.stop_below_m_s, plant.t_s,
            fv.tobytes(), rv.tobytes(), float(pv[E_FDX]), float(pv[E_RDX]), tuple(c.t_s for c in p.rail_changes))


def run_kernel_batch(runs, scenario, blocks, columns=None) -> list[tuple[int, str]]:
    """closed_loop_batch over ``runs`` ((plant, law, estimator, supervisor), all of one :func:`batch_key`;
    each plant reset), writing ``blocks[c]`` (steps x TRACE_FIELDS) as :func:`run_kernel` writes its block,
    or only the fields ``columns`` (indices into TRACE_FIELDS, ascending, with torque_command_nm's 5: the
    non-finite command's report reads it; blocks' last axis as long); per run (steps run, "" or the error
    the one-case kernel would raise). The objects are left in the
    state the one-case kernel leaves them in (plant, generators, sensors, estimator, law)."""
    from railslip_sim.plants.protocol import substeps

    nc = len(runs)
    dt = scenario.control_period_s
    n = blocks.shape[1]
    p0 = runs[0][0].params
    n_sub, h = substeps(dt, p0.plant_step_s)
    pv0, fv, rv = runs[0][0]._pack()[:3]
    n_rc = len(p0.rail_changes)
    X, TS, CMD, CURVE = np.empty((4, nc)), np.empty(nc), np.empty(nc), np.empty(nc)
    P = np.empty((pv0.shape[0], nc))
    base, rc_mu, rc_smax, rc_kappa = np.empty((nc, 3)), np.empty((nc, n_rc)), np.empty((nc, n_rc)), np.empty((nc, n_rc))
    SP, SS, EP, ES = np.empty((nc, N_COUNT)), np.zeros((nc, C_COUNT)), np.empty((nc, Q_COUNT)), np.empty((nc, X_COUNT))
    LP, LS = np.empty((nc, L_COUNT)), np.empty((nc, S_COUNT))
    lines = [len(plant.sensor_chain.delay_line) for plant, *_ in runs]
    DLT, DLV = np.empty((nc, max(lines) + n + 1)), np.empty((nc, max(lines) + n + 1))
    normals, uniforms, saved = [], [], []
    kinds = None
    for c, (plant, law, est, sup) in enumerate(runs):
        p = plant.params
        P[:, c] = plant._pack()[0]
        base[c] = p.adhesion.mu_max, p.adhesion.s_max, p.adhesion.kappa
        for i, change in enumerate(p.rail_changes):
            rc_mu[c, i], rc_smax[c, i], rc_kappa[c, i] = change.curve.mu_max, change.curve.s_max, change.curve.kappa
        curve = plant._curve
        changes = p.rail_changes
        CURVE[c] = -1 if curve is p.adhesion or not any(ch.curve is curve for ch in changes) else \
            max(i for i, ch in enumerate(changes) if ch.curve is curve)
        X[:, c] = plant.x
        TS[c], CMD[c] = plant.t_s, plant.command_nm
        chain = plant.sensor_chain
        sp, ss, dl_t, dl_v = _sensor_arrays(chain, n)
        SP[c], SS[c] = sp, ss
        DLT[c, :dl_t.shape[0]], DLV[c, :dl_v.shape[0]] = dl_t, dl_v
        est_kind, EP[c], ES[c] = _est_arrays(est)
        law_kind, tracking, loop, LP[c], LS[c] = _law_arrays(law)
        kinds = (est_kind, law_kind, tracking, loop, bool(law.uses_acceleration),
                 sup.state_code if sup is not None else math.nan)
        # the noise: at most one normal per channel and step (omega, v, dv/dt) and two uniforms per outlier
        # draw (omega, v); drawn here in the order the kernel takes them, the generators set back after
        m = chain.model
        n_norm = n * sum(1 for on in (m.wheel_speed_noise_rad_s > 0.0 or m.wheel_speed_noise_relative > 0.0,
                                      m.velocity_noise_m_s > 0.0 or m.velocity_noise_relative > 0.0,
                                      m.accel_noise_m_s2 > 0.0) if on)
        n_unif = 4 * n if m.outlier_probability > 0.0 else 0
        saved.append((plant.rng.bit_generator.state, chain.outlier_rng.bit_generator.state))
        normals.append(plant.rng.standard_normal(n_norm))
        uniforms.append(chain.outlier_rng.random(n_unif))
    width = max(1, max(a.shape[0] for a in normals))
    NORM = np.zeros((nc, width))
    for c, a in enumerate(normals):
        NORM[c, :a.shape[0]] = a
    width = max(1, max(a.shape[0] for a in uniforms))
    UNIF = np.zeros((nc, width))
    for c, a in enumerate(uniforms):
        UNIF[c, :a.shape[0]] = a
    est_kind, law_kind, tracking, loop, uses_accel, sup_state = kinds
    stop = math.nan if scenario.stop_below_m_s is None else float(scenario.stop_below_m_s)
    prof = scenario.slip_profile.points
    prof_t = np.array([t for t, _ in prof], dtype=np.float64)
    prof_s = np.array([s for _, s in prof], dtype=np.float64)
    rc_t = np.array([ch.t_s for ch in p0.rail_changes], dtype=np.float64)
    out_k, out_err = np.zeros(nc, dtype=np.int64), np.zeros(nc, dtype=np.int64)
    sel = np.arange(31, dtype=np.int64) if columns is None else np.asarray(columns, dtype=np.int64)
    if sel.shape[0] != blocks.shape[2] or (columns is not None and 5 not in columns):
        raise ValueError(f"trace columns {columns} for a block of {blocks.shape[2]} fields (5 must be kept)")
    command_at = int(np.searchsorted(sel, 5)) if columns is not None else 5
    closed_loop_batch(n, blocks, X, TS, CMD, CURVE, P, base, fv, rv, rc_t, rc_mu, rc_smax, rc_kappa, n_sub, h,
                      NORM, UNIF, SP, SS, DLT, DLV, est_kind, EP, ES, law_kind, tracking, loop, LP, LS, uses_accel,
                      sup_state, stop, prof_t, prof_s, dt, out_k, out_err, sel, np.empty(19))
    out = []
    for c, (plant, law, est, _sup) in enumerate(runs):
        p = plant.params
        plant.x = [float(x) for x in X[:, c]]
        plant.t_s, plant.command_nm = float(TS[c]), float(CMD[c])
        plant._curve = p.adhesion if int(CURVE[c]) < 0 else p.rail_changes[int(CURVE[c])].curve
        chain = plant.sensor_chain
        ss = SS[c]
        for rng, state, used, drawn in ((plant.rng, saved[c][0], int(ss[C_NI]), normals[c].shape[0]),
                                        (chain.outlier_rng, saved[c][1], int(ss[C_UI]), uniforms[c].shape[0])):
            if used == drawn:  # the run took every number drawn: the generator is where the one-case kernel leaves it
                continue
            rng.bit_generator.state = state  # advanced by what the run took, as the one-case kernel leaves it
            if rng is plant.rng:
                rng.standard_normal(used)
            else:
                rng.random(used)
        _sensor_back(chain, ss, DLT[c], DLV[c])
        _est_back(est, ES[c])
        _law_back(law, LS[c])
        k = int(out_k[c])
        err = f"{type(plant).__name__}.step: non-finite torque command {float(blocks[c, k, command_at])!r}" if out_err[c] else ""
        out.append((k, err))
    return out


def _chunks(loop_fn, block, args, common, progress):
    """Run the kernel over all steps, in 20 chunks when there is a progress callback."""
    n = block.shape[1]
    chunk = n if progress is None else max(1, n // 20)
    k = err = k0 = 0
    while k0 < n:
        k1 = min(n, k0 + chunk)
        k, err = loop_fn(k0, k1, block, *args, *common)
        if progress is not None:
            progress(k / n)
        if err or k < k1:
            break
        k0 = k1
    return k, err


def _finish(plant, law, estimator, ls, es, block, k, err) -> int:
    _est_back(estimator, es)
    _law_back(law, ls)
    if err:
        raise ValueError(f"{type(plant).__name__}.step: non-finite torque command {float(block[5, k])!r}")
    return k
