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
    i = int(pos)
    last = values.shape[0] - 2
    if i > last:
        i = last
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


@_jit(f"{_F}({_A}, {_F})")
def _normal(pv, t):
    """EP07BogieParams.normal_force: N(t)."""
    return pv[E_N0] * (1.0 + pv[E_OSC] * math.sin(2.0 * math.pi * pv[E_FN] * t))


@_jit(f"void({_A}, {_F}, {_A}, {_A}, {_A}, {_F}, {_A})")
def _ep07_rhs_n(x, t_z, pv, friction, resistance, normal, out):
    """ep07_rhs with N(t) given (RK4 needs it at t, t + h/2 twice, t + h: computed once each)."""
    omega, v, t_n = x[0], x[1], x[2]
    sreg = pv[E_SREG]
    den = v if abs(v) >= sreg else math.copysign(sreg, v)
    s = (omega * pv[E_R] - v) / den
    factor = (7.5 / (3.6 * abs(v) + 44.0) + 0.161) / _CK_AT_REST if pv[E_CK] != 0.0 else 1.0
    f_a = _mu59(pv[E_MU], pv[E_SMAX], pv[E_KAPPA], s) * factor * normal
    out[0] = (t_n - pv[E_R] * f_a - _table(friction, pv[E_FDX], omega)) / pv[E_J]
    out[1] = (f_a - _table(resistance, pv[E_RDX], v)) / pv[E_M]
    out[2] = (pv[E_GAIN] * t_z - t_n) / pv[E_LAG] if pv[E_LAG] > 0.0 else 0.0
    out[3] = v


@_jit(f"void({_F}, {_A}, {_F}, {_A}, {_A}, {_A}, {_A})")
def _ep07_rhs(t, x, t_z, pv, friction, resistance, out):
    """ep07_rhs (eqs. (1)-(5)) into ``out``."""
    _ep07_rhs_n(x, t_z, pv, friction, resistance, _normal(pv, t), out)


@_jit(f"void({_F}, {_A}, {_F}, {_F}, int64, {_A}, {_A}, {_A}, float64[:, :])")
def ep07_rk4_into(t_s, x, u, h, n, pv, friction, resistance, work):
    """protocol.rk4 with ep07_rhs in place: n steps of length h from (t_s, x), u held, into x;
    ``work`` is scratch of shape (5, len(x)) (the offline kernel steps without allocating)."""
    k = x.shape[0]
    k1, k2, k3, k4, xs = work[0], work[1], work[2], work[3], work[4]
    t = t_s
    n_t = _normal(pv, t)
    for _ in range(n):
        n_half, n_end = _normal(pv, t + 0.5 * h), _normal(pv, t + h)
        _ep07_rhs_n(x, u, pv, friction, resistance, n_t, k1)
        for i in range(k):
            xs[i] = x[i] + 0.5 * h * k1[i]
        _ep07_rhs_n(xs, u, pv, friction, resistance, n_half, k2)
        for i in range(k):
            xs[i] = x[i] + 0.5 * h * k2[i]
        _ep07_rhs_n(xs, u, pv, friction, resistance, n_half, k3)
        for i in range(k):
            xs[i] = x[i] + h * k3[i]
        _ep07_rhs_n(xs, u, pv, friction, resistance, n_end, k4)
        for i in range(k):
            x[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        t += h
        n_t = n_end  # N at the new t: the same t + h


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


@_jit(f"void({_F}, {_A}, {_F}, {_A}, {_A})")
def _rig_rhs(t, x, t_z, pv, out):
    """rig_rhs (mechanics, dq currents, current-loop PI) into ``out``."""
    omega_1, omega_2, i_d, i_q, z_d, z_q = x[0], x[1], x[2], x[3], x[4], x[5]
    r2, sreg = pv[P_R2], pv[P_SREG]
    v = omega_2 * r2
    den = v if abs(v) >= sreg else math.copysign(sreg, v)
    s = (omega_1 * pv[P_R1] - v) / den
    normal = pv[P_N] * (1.0 + pv[P_OSC] * math.sin(2.0 * math.pi * pv[P_FN] * t))
    f_a = _mu59(pv[P_MU], pv[P_SMAX], pv[P_KAPPA], s) * normal
    pp, psi, l_d, l_q, r_s, w_c = pv[P_PP], pv[P_PSI], pv[P_LD], pv[P_LQ], pv[P_RS], pv[P_WC]
    t_e = 1.5 * pp * (psi * i_q + (l_d - l_q) * i_d * i_q)
    if pv[P_SPEED_LOAD] == 0.0:
        t_load = pv[P_TL] if omega_2 > 0.0 else 0.0
    else:
        t_load = pv[P_KL] * (omega_2 - pv[P_W2REF])
    out[0] = (t_e - pv[P_R1] * f_a - pv[P_B1] * omega_1) / pv[P_J1]
    out[1] = (r2 * f_a - t_load - pv[P_B2] * omega_2) / pv[P_J2]
    omega_e = pp * omega_1
    i_lim = pv[P_ILIM]
    i_q_ref = max(-i_lim, min(i_lim, t_z / (1.5 * pp * psi)))
    e_d, e_q = -i_d, i_q_ref - i_q
    kp_d, kp_q = l_d * w_c, l_q * w_c
    ki = r_s * w_c
    u_d = kp_d * e_d + ki * z_d - omega_e * l_q * i_q
    u_q = kp_q * e_q + ki * z_q + omega_e * (l_d * i_d + psi)
    u_max = pv[P_UDC] / math.sqrt(3.0)
    u_d = max(-u_max, min(u_max, u_d))
    u_q = max(-u_max, min(u_max, u_q))
    out[2] = (u_d - r_s * i_d + omega_e * l_q * i_q) / l_d
    out[3] = (u_q - r_s * i_q - omega_e * (l_d * i_d + psi)) / l_q
    out[4] = e_d
    out[5] = e_q
    out[6] = omega_2 * r2


@_jit(f"void({_F}, {_A}, {_F}, {_F}, int64, {_A}, float64[:, :])")
def rig_rk4_into(t_s, x, u, h, n, pv, work):
    """protocol.rk4 with rig_rhs in place: n steps of length h from (t_s, x), u held, into x;
    ``work`` is scratch of shape (5, len(x))."""
    k = x.shape[0]
    k1, k2, k3, k4, xs = work[0], work[1], work[2], work[3], work[4]
    t = t_s
    for _ in range(n):
        _rig_rhs(t, x, u, pv, k1)
        for i in range(k):
            xs[i] = x[i] + 0.5 * h * k1[i]
        _rig_rhs(t + 0.5 * h, xs, u, pv, k2)
        for i in range(k):
            xs[i] = x[i] + 0.5 * h * k2[i]
        _rig_rhs(t + 0.5 * h, xs, u, pv, k3)
        for i in range(k):
            xs[i] = x[i] + h * k3[i]
        _rig_rhs(t + h, xs, u, pv, k4)
        for i in range(k):
            x[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        t += h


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
