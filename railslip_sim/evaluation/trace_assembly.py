# SPDX-License-Identifier: Apache-2.0
"""Traces from topic samples: the bridge between messages (live, or read from a bag) and the
metrics and plots of the offline runner. Pure Python: callers decode messages with the contract
and hand in (stamp_ns, values).

The time base is the ground-truth stream (one sample per control period). The controller state,
the torque command and the desired slip are joined on equal stamps; a stamp a stream does not
have gives NaN there (a dropped or never-sent sample stays visible as a gap).
"""

from __future__ import annotations

import math

import numpy as np

# trace name <- (stream, field)
_FROM_TRUTH = {
    "slip": "slip", "adhesion_force_n": "adhesion_force_n", "available_force_n": "available_force_n",
    "normal_force_n": "normal_force_n", "velocity_m_s": "velocity_m_s",
    "wheel_speed_rad_s": "wheel_speed_rad_s", "torque_nm": "torque_nm", "distance_m": "distance_m",
}
_FROM_STATE = {"t_nd_nm": "t_nd_nm", "filter_state_nm": "filter_state_nm", "c_mu": "c_mu", "c_f1": "c_f1",
               "c_f2": "c_f2", "a_1": "a_1", "a_2": "a_2", "status_code": "status_code",
               "controller_slip": "slip", "controller_s_d": "desired_slip"}


class TraceAssembler:
    def __init__(self) -> None:
        self.truth: dict[int, dict[str, float]] = {}
        self.state: dict[int, dict[str, float]] = {}
        self.command: dict[int, float] = {}
        self.desired: dict[int, float] = {}

    def add_ground_truth(self, stamp_ns: int, values: dict[str, float]) -> None:
        self.truth[stamp_ns] = values

    def add_controller_state(self, stamp_ns: int, values: dict[str, float]) -> None:
        # the first state for a stamp is the step's: a watchdog's (a frozen clock, lockstep merely
        # slow) carries the last answered sample's stamp or an earlier one (the node clock behind
        # the samples) and the state of a later moment; it must not replace that step's state
        self.state.setdefault(stamp_ns, values)

    def add_torque_command(self, stamp_ns: int, torque_nm: float) -> None:
        # the first command for a stamp is the step's; later ones (watchdog ramps) do not replace it
        self.command.setdefault(stamp_ns, torque_nm)

    def add_desired_slip(self, stamp_ns: int, s_d: float) -> None:
        self.desired[stamp_ns] = s_d

    def __len__(self) -> int:
        return len(self.truth)

    def traces(self) -> dict[str, np.ndarray]:
        """Arrays on the ground-truth stamps, in time order; t_s from the stamps."""
        if not self.truth:
            raise ValueError("no ground-truth samples: nothing to evaluate")
        stamps = sorted(self.truth)
        nan = math.nan
        out = {"t_s": np.array(stamps, dtype=float) * 1e-9}
        for name, field in _FROM_TRUTH.items():
            out[name] = np.array([self.truth[k].get(field, nan) for k in stamps])
        for name, field in _FROM_STATE.items():
            out[name] = np.array([self.state.get(k, {}).get(field, nan) for k in stamps])
        out["torque_command_nm"] = np.array([self.command.get(k, nan) for k in stamps])
        out["s_d"] = np.array([self.desired.get(k, self.state.get(k, {}).get("desired_slip", nan))
                               for k in stamps])
        out["tracking"] = np.isin(out["status_code"], (1.0, 2.0)).astype(float)
        return out



# -- the same join on whole arrays (bulk-decoded bags) ---------------------------------------------
class Stream:
    """One topic's samples as arrays: ``stamps_ns`` (int64, arrival order) and one float column
    per field, the form :mod:`railslip_sim.evaluation.bulk_decode` gives."""

    def __init__(self, stamps_ns: np.ndarray, columns: dict[str, np.ndarray], keep: str = "last") -> None:
        stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
        order = np.argsort(stamps_ns, kind="stable")  # equal stamps stay in arrival order
        ordered = stamps_ns[order]
        if keep == "last":
            chosen = np.append(ordered[1:] != ordered[:-1], True) if ordered.size else np.zeros(0, bool)
        elif keep == "first":
            chosen = np.insert(ordered[1:] != ordered[:-1], 0, True) if ordered.size else np.zeros(0, bool)
        else:
            raise ValueError(f"keep must be 'first' or 'last', got {keep!r}")
        self.stamps_ns = ordered[chosen]
        self.columns = {name: np.asarray(col, dtype=float)[order[chosen]] for name, col in columns.items()}

    def on(self, stamps_ns: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(values at ``stamps_ns``, whether the stream has that stamp); NaN where it has not, or
        where it has no such field."""
        out = np.full(stamps_ns.size, math.nan)
        if self.stamps_ns.size == 0:
            return out, np.zeros(stamps_ns.size, dtype=bool)
        pos = np.minimum(np.searchsorted(self.stamps_ns, stamps_ns), self.stamps_ns.size - 1)
        hit = self.stamps_ns[pos] == stamps_ns
        column = self.columns.get(name)
        if column is not None:
            out[hit] = column[pos[hit]]
        return out, hit


def assemble(truth: Stream, state: Stream | None = None, command: Stream | None = None,
             desired: Stream | None = None) -> dict[str, np.ndarray]:
    """What :meth:`TraceAssembler.traces` gives for the same samples, from whole arrays: ground
    truth and desired slip keep the last sample of a stamp, the controller state and the torque
    command (column ``torque_nm``) the first (the step's; a watchdog's comes later with a step's or
    an earlier stamp). Build those two streams with ``keep="first"``."""
    if truth.stamps_ns.size == 0:
        raise ValueError("no ground-truth samples: nothing to evaluate")
    empty = Stream(np.zeros(0, np.int64), {})
    state, command, desired = state or empty, command or empty, desired or empty
    stamps = truth.stamps_ns
    out = {"t_s": np.array(stamps, dtype=float) * 1e-9}
    for name, fld in _FROM_TRUTH.items():
        out[name] = truth.on(stamps, fld)[0]
    for name, fld in _FROM_STATE.items():
        out[name] = state.on(stamps, fld)[0]
    out["torque_command_nm"] = command.on(stamps, "torque_nm")[0]
    s_d, has = desired.on(stamps, "s_d")
    out["s_d"] = np.where(has, s_d, state.on(stamps, "desired_slip")[0])
    out["tracking"] = np.isin(out["status_code"], (1.0, 2.0)).astype(float)
    return out
