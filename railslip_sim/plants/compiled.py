# SPDX-License-Identifier: Apache-2.0
"""Compiled RK4 for the EP07 bogie and the PMSM rig (numba), with the pure Python as fallback.

The readable model is the plant module's ``rhs`` (``ep07_rhs``, ``rig_rhs``) and the one
integrator :func:`railslip_sim.plants.protocol.rk4`. This module holds the same arithmetic in
the same order, compiled with ``numba.njit`` (no ``fastmath``, so IEEE operations as CPython
does them): a whole control period's RK4 sub-steps run in one call. Beyond the paper: speed only.

Selection is automatic: a plant integrates with its compiled kernel when numba imports (and
the plant's parameters are of the kinds the kernel knows), else with the pure Python; the
environment variable ``RAILSLIP_COMPILED=0`` forces the pure Python, and a plant's
``use_compiled = False`` does so for that plant. Both give the same traces to 1e-9
(tests/unit/test_compiled_plants.py, on the Sec. 3 run and on the PMSM rig).

The kernels have explicit signatures, so they are compiled when this module is imported (a node
pays it at start-up, not in its first control step), and cached (``cache=True``) under
``$NUMBA_CACHE_DIR``, by default ``~/.cache/railslip/numba`` (outside the source tree): only the
first import in a fresh environment pays the compile time (several seconds on a loaded machine);
later imports load the cache.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

__all__ = ["AVAILABLE", "ENABLED", "REASON", "enabled", "ep07_derivatives", "ep07_rk4", "ep07_rk4_into", "rig_derivatives", "rig_rk4", "rig_rk4_into"]

os.environ.setdefault("NUMBA_CACHE_DIR", str(Path.home() / ".cache" / "railslip" / "numba"))

try:  # the fallback is chosen here, once
    import numba

    AVAILABLE = True
    REASON = f"numba {numba.__version__}"
except ImportError as exc:  # pragma: no cover - exercised where numba is absent
    numba = None
    AVAILABLE = False
    REASON = f"numba not importable ({exc}): pure Python"


def enabled() -> bool:
    """True when plants integrate compiled: numba imports and RAILSLIP_COMPILED is not 0."""
    return AVAILABLE and os.environ.get("RAILSLIP_COMPILED", "1").strip().lower() not in ("0", "false", "no")


ENABLED = enabled()  # read once: what plants with use_compiled = None do


def _jit(signature):
    """numba.njit with an explicit signature: compiled (or loaded from the cache) at import, so that a
    node pays the compile time at start-up and not in its first control step."""
    def wrap(func):
        return numba.njit(signature, cache=True, nogil=True)(func) if AVAILABLE else func
    return wrap


_F, _A = "float64", "float64[:]"


_CK_AT_REST = 7.5 / 44.0 + 0.161  # as ep07_bogie._CK_AT_REST


@_jit(f"{_F}({_A}, {_F}, {_F})")
def _table(values, dx, x):
    """OddLookupTable.__call__."""
    a = abs(x)
    pos = a / dx
    last = values.shape[0] - 2
    i = int(pos) if pos < last else last  # min(int(pos), last), and last for an infinite or NaN x (int() of it: UB)
    y0 = values[i]
    y = y0 + (values[i + 1] - y0) * (pos - i)
    return y if x >= 0.0 else -y


@_jit(f"{_F}({_F}, {_F}, {_F}, {_F})")
def _mu59(mu_max, s_max, k, s):
    """AdhesionCurve59.mu, eq. (59)."""
    a = abs(s)
    if k == 2.0:
        value = 2.0 * mu_max * s_max * a / (s_max * s_max + a * a)
    else:
        value = 2.0 * mu_max * (s_max * a) ** (0.5 * k) / (s_max**k + a**k)
    return value if s >= 0.0 else -value


# EP07 parameter vector: the order in which ep07_pack() fills it
(E_R, E_J, E_M, E_N0, E_OSC, E_FN, E_LAG, E_GAIN, E_MU, E_SMAX, E_KAPPA, E_CK, E_SREG, E_FDX, E_RDX) = range(15)


# the EP07 parameters as one tuple of floats (in pv's order): read once per call, then held in registers (a
# parameter read from the array in every evaluation of the derivatives cost the RK4 ~40 % more)
_EP = "UniTuple(float64, 15)"


@_jit(f"{_EP}({_A})")
def ep07_params(pv):
    """pv (ep07_pack's order) as a tuple."""
    return (pv[0], pv[1], pv[2], pv[3], pv[4], pv[5], pv[6], pv[7], pv[8], pv[9], pv[10], pv[11], pv[12], pv[13],
            pv[14])


@_jit(f"{_F}({_EP}, {_F})")
def _normal(p, t):
    """EP07BogieParams.normal_force: N(t)."""
    return p[E_N0] * (1.0 + p[E_OSC] * math.sin(2.0 * math.pi * p[E_FN] * t))


@_jit(f"UniTuple({_F}, 4)({_F}, {_F}, {_F}, {_F}, {_F}, {_EP}, {_A}, {_A})")
def _ep07_rhs_s(omega, v, t_n, t_z, normal, p, friction, resistance):
    """ep07_rhs at the state (omega, v, T_N, distance) with N(t) given: (d omega/dt, dv/dt, dT_N/dt,
    d distance/dt). RK4 needs N at t, t + h/2 twice and t + h: computed once each."""
    r, j, m, _n0, _osc, _fn, lag, gain, mu_max, s_max, kappa, ck, sreg, fdx, rdx = p
    den = v if abs(v) >= sreg else math.copysign(sreg, v)
    s = (omega * r - v) / den
    factor = (7.5 / (3.6 * abs(v) + 44.0) + 0.161) / _CK_AT_REST if ck != 0.0 else 1.0
    f_a = _mu59(mu_max, s_max, kappa, s) * factor * normal
    d_omega = (t_n - r * f_a - _table(friction, fdx, omega)) / j
    d_v = (f_a - _table(resistance, rdx, v)) / m
    d_tn = (gain * t_z - t_n) / lag if lag > 0.0 else 0.0
    return d_omega, d_v, d_tn, v


@_jit(f"void({_F}, {_A}, {_F}, {_A}, {_A}, {_A}, {_A})")
def _ep07_rhs(t, x, t_z, pv, friction, resistance, out):
    """ep07_rhs (eqs. (1)-(5)) into ``out``."""
    p = ep07_params(pv)
    out[0], out[1], out[2], out[3] = _ep07_rhs_s(x[0], x[1], x[2], t_z, _normal(p, t), p, friction, resistance)


@_jit(f"void({_F}, {_A}, {_F}, {_F}, int64, {_A}, {_A}, {_A}, float64[:, :])")
def ep07_rk4_into(t_s, x, u, h, n, pv, friction, resistance, work):
    """protocol.rk4 with ep07_rhs in place: n steps of length h from (t_s, x), u held, into x.

    The state is held in four floats and the parameters in a tuple for the whole call, so the
    sub-steps run in registers; the arithmetic is protocol.rk4's, operation for operation (x_i +
    0.5 h k1_i, ..., x_i + h/6 (k1_i + 2 k2_i + 2 k3_i + k4_i)). ``work`` (shape (5, 4)) is not
    needed any more; kept so that callers need not change."""
    p = ep07_params(pv)
    w, v, tn, d = x[0], x[1], x[2], x[3]
    t = t_s
    n_t = _normal(p, t)
    for _ in range(n):
        n_half, n_end = _normal(p, t + 0.5 * h), _normal(p, t + h)
        a0, a1, a2, a3 = _ep07_rhs_s(w, v, tn, u, n_t, p, friction, resistance)
        b0, b1, b2, b3 = _ep07_rhs_s(w + 0.5 * h * a0, v + 0.5 * h * a1, tn + 0.5 * h * a2, u, n_half, p, friction,
                                     resistance)
        c0, c1, c2, c3 = _ep07_rhs_s(w + 0.5 * h * b0, v + 0.5 * h * b1, tn + 0.5 * h * b2, u, n_half, p, friction,
                                     resistance)
        d0, d1, d2, d3 = _ep07_rhs_s(w + h * c0, v + h * c1, tn + h * c2, u, n_end, p, friction, resistance)
        w = w + h / 6.0 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
        v = v + h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        tn = tn + h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        d = d + h / 6.0 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
        t += h
        n_t = n_end  # N at the new t: the same t + h
    x[0], x[1], x[2], x[3] = w, v, tn, d


@_jit(f"{_A}({_F}, {_A}, {_F}, {_F}, int64, {_A}, {_A}, {_A})")
def ep07_rk4(t_s, x0, u, h, n, pv, friction, resistance):
    """protocol.rk4 with ep07_rhs: n steps of length h from (t_s, x0), u held; returns x."""
    x = x0.copy()
    ep07_rk4_into(t_s, x, u, h, n, pv, friction, resistance, np.empty((5, x.shape[0])))
    return x


@_jit(f"{_A}({_F}, {_A}, {_F}, {_A}, {_A}, {_A})")
def ep07_derivatives(t, x, u, pv, friction, resistance):
    """ep07_rhs at (t, x, u) as an array."""
    out = np.empty(x.shape[0])
    _ep07_rhs(t, x, u, pv, friction, resistance, out)
    return out


def ep07_pack(params, curve):
    """(pv, friction samples, resistance samples) for ep07_rk4, or None if the kernel does not
    know these parameters (tables that are not OddLookupTables, a curve that is not eq. (59))."""
    from railslip_control.models.adhesion import AdhesionCurve59
    from railslip_sim.plants.ep07_bogie import CURTIUS_KNIFFLER, NO_SPEED_DEPENDENCE
    from railslip_sim.plants.lookup_table import OddLookupTable

    p = params
    if not (type(p.friction) is OddLookupTable and type(p.resistance) is OddLookupTable
            and type(curve) is AdhesionCurve59 and p.speed_dependence in (NO_SPEED_DEPENDENCE, CURTIUS_KNIFFLER)):
        return None  # e.g. the polach_type speed dependence: the pure Python integrates it
    pv = np.array([p.wheel_radius_m, p.wheel_inertia_kg_m2, p.mass_kg, p.n0, p.normal_force_oscillation,
                   p.normal_force_frequency_hz, p.torque_lag_s, p.torque_gain, curve.mu_max, curve.s_max,
                   curve.kappa, 1.0 if p.speed_dependence == CURTIUS_KNIFFLER else 0.0,
                   p.slip_regularisation_m_s, p.friction.dx, p.resistance.dx], dtype=np.float64)
    return pv, np.array(p.friction.values, dtype=np.float64), np.array(p.resistance.values, dtype=np.float64)


# PMSM rig parameter vector: the order in which rig_pack() fills it
(P_PP, P_PSI, P_LD, P_LQ, P_RS, P_UDC, P_ILIM, P_WC, P_R1, P_R2, P_J1, P_J2, P_B1, P_B2, P_N, P_OSC, P_FN,
 P_MU, P_SMAX, P_KAPPA, P_SPEED_LOAD, P_TL, P_KL, P_W2REF, P_SREG) = range(25)


_RP = "UniTuple(float64, 25)"


@_jit(f"{_RP}({_A})")
def rig_params(pv):
    """pv (rig_pack's order) as a tuple (read once per call, held in registers)."""
    return (pv[0], pv[1], pv[2], pv[3], pv[4], pv[5], pv[6], pv[7], pv[8], pv[9], pv[10], pv[11], pv[12], pv[13],
            pv[14], pv[15], pv[16], pv[17], pv[18], pv[19], pv[20], pv[21], pv[22], pv[23], pv[24])


@_jit(f"{_F}({_RP}, {_F})")
def _rig_normal(p, t):
    """PMSMRigParams' N(t)."""
    return p[P_N] * (1.0 + p[P_OSC] * math.sin(2.0 * math.pi * p[P_FN] * t))


@_jit(f"UniTuple({_F}, 7)({_F}, {_F}, {_F}, {_F}, {_F}, {_F}, {_F}, {_F}, {_RP})")
def _rig_rhs_s(omega_1, omega_2, i_d, i_q, z_d, z_q, t_z, normal, p):
    """rig_rhs (mechanics, dq currents, current-loop PI) at the state (omega_1, omega_2, i_d, i_q, z_d,
    z_q, distance) with N(t) given: the seven derivatives."""
    r2, sreg = p[P_R2], p[P_SREG]
    v = omega_2 * r2
    den = v if abs(v) >= sreg else math.copysign(sreg, v)
    s = (omega_1 * p[P_R1] - v) / den
    f_a = _mu59(p[P_MU], p[P_SMAX], p[P_KAPPA], s) * normal
    pp, psi, l_d, l_q, r_s, w_c = p[P_PP], p[P_PSI], p[P_LD], p[P_LQ], p[P_RS], p[P_WC]
    t_e = 1.5 * pp * (psi * i_q + (l_d - l_q) * i_d * i_q)
    if p[P_SPEED_LOAD] == 0.0:
        t_load = p[P_TL] if omega_2 > 0.0 else 0.0
    else:
        t_load = p[P_KL] * (omega_2 - p[P_W2REF])
    d_omega_1 = (t_e - p[P_R1] * f_a - p[P_B1] * omega_1) / p[P_J1]
    d_omega_2 = (r2 * f_a - t_load - p[P_B2] * omega_2) / p[P_J2]
    omega_e = pp * omega_1
    i_lim = p[P_ILIM]
    i_q_ref = max(-i_lim, min(i_lim, t_z / (1.5 * pp * psi)))
    e_d, e_q = -i_d, i_q_ref - i_q
    kp_d, kp_q = l_d * w_c, l_q * w_c
    ki = r_s * w_c
    u_d = kp_d * e_d + ki * z_d - omega_e * l_q * i_q
    u_q = kp_q * e_q + ki * z_q + omega_e * (l_d * i_d + psi)
    u_max = p[P_UDC] / math.sqrt(3.0)
    u_d = max(-u_max, min(u_max, u_d))
    u_q = max(-u_max, min(u_max, u_q))
    d_i_d = (u_d - r_s * i_d + omega_e * l_q * i_q) / l_d
    d_i_q = (u_q - r_s * i_q - omega_e * (l_d * i_d + psi)) / l_q
    return d_omega_1, d_omega_2, d_i_d, d_i_q, e_d, e_q, omega_2 * r2


@_jit(f"void({_F}, {_A}, {_F}, {_A}, {_A})")
def _rig_rhs(t, x, t_z, pv, out):
    """rig_rhs (mechanics, dq currents, current-loop PI) into ``out``."""
    p = rig_params(pv)
    out[0], out[1], out[2], out[3], out[4], out[5], out[6] = _rig_rhs_s(
        x[0], x[1], x[2], x[3], x[4], x[5], t_z, _rig_normal(p, t), p)


@_jit(f"void({_F}, {_A}, {_F}, {_F}, int64, {_A}, float64[:, :])")
def rig_rk4_into(t_s, x, u, h, n, pv, work):
    """protocol.rk4 with rig_rhs in place: n steps of length h from (t_s, x), u held, into x; the state
    in seven floats and the parameters in a tuple for the whole call, protocol.rk4's arithmetic
    operation for operation, N(t) once per stage time. ``work`` is not needed any more (kept for callers)."""
    p = rig_params(pv)
    x0, x1, x2, x3, x4, x5, x6 = x[0], x[1], x[2], x[3], x[4], x[5], x[6]
    t = t_s
    n_t = _rig_normal(p, t)
    for _ in range(n):
        g = 0.5 * h
        n_half, n_end = _rig_normal(p, t + 0.5 * h), _rig_normal(p, t + h)
        a0, a1, a2, a3, a4, a5, a6 = _rig_rhs_s(x0, x1, x2, x3, x4, x5, u, n_t, p)
        b0, b1, b2, b3, b4, b5, b6 = _rig_rhs_s(x0 + g * a0, x1 + g * a1, x2 + g * a2, x3 + g * a3, x4 + g * a4,
                                                x5 + g * a5, u, n_half, p)
        c0, c1, c2, c3, c4, c5, c6 = _rig_rhs_s(x0 + g * b0, x1 + g * b1, x2 + g * b2, x3 + g * b3, x4 + g * b4,
                                                x5 + g * b5, u, n_half, p)
        d0, d1, d2, d3, d4, d5, d6 = _rig_rhs_s(x0 + h * c0, x1 + h * c1, x2 + h * c2, x3 + h * c3, x4 + h * c4,
                                                x5 + h * c5, u, n_end, p)
        q = h / 6.0
        x0 = x0 + q * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
        x1 = x1 + q * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        x2 = x2 + q * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        x3 = x3 + q * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
        x4 = x4 + q * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
        x5 = x5 + q * (a5 + 2.0 * b5 + 2.0 * c5 + d5)
        x6 = x6 + q * (a6 + 2.0 * b6 + 2.0 * c6 + d6)
        t += h
        n_t = n_end  # N at the new t: the same t + h
    x[0], x[1], x[2], x[3], x[4], x[5], x[6] = x0, x1, x2, x3, x4, x5, x6


@_jit(f"{_A}({_F}, {_A}, {_F}, {_F}, int64, {_A})")
def rig_rk4(t_s, x0, u, h, n, pv):
    """protocol.rk4 with rig_rhs: n steps of length h from (t_s, x0), u held; returns x."""
    x = x0.copy()
    rig_rk4_into(t_s, x, u, h, n, pv, np.empty((5, x.shape[0])))
    return x


@_jit(f"{_A}({_F}, {_A}, {_F}, {_A})")
def rig_derivatives(t, x, u, pv):
    """rig_rhs at (t, x, u) as an array."""
    out = np.empty(x.shape[0])
    _rig_rhs(t, x, u, pv, out)
    return out


def rig_pack(p):
    """pv for rig_rk4, or None if the kernel does not know these parameters."""
    from railslip_control.models.adhesion import AdhesionCurve59

    if type(p.adhesion) is not AdhesionCurve59:
        return None
    return np.array([float(p.pole_pairs), p.flux_linkage_wb, p.inductance_d_h, p.inductance_q_h,
                     p.stator_resistance_ohm, p.dc_link_v, p.current_limit_a, p.current_loop_bandwidth_rad_s,
                     p.driving_radius_m, p.receiving_radius_m, p.driving_inertia_kg_m2, p.receiving_inertia_kg_m2,
                     p.driving_friction_nm_s_rad, p.receiving_friction_nm_s_rad, p.normal_force_n,
                     p.normal_force_oscillation, p.normal_force_frequency_hz, p.adhesion.mu_max, p.adhesion.s_max,
                     p.adhesion.kappa, 0.0 if p.load_mode == "torque" else 1.0, p.load_torque_nm,
                     p.load_gain_nm_s_rad, p.load_speed_ref_rad_s, p.slip_regularisation_m_s], dtype=np.float64)
