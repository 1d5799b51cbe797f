# SPDX-License-Identifier: Apache-2.0
"""The UUB claim of Theorems 1-6: the ultimate bound is eps / K_min, so raising K shrinks the slip
error, raising K_T (K_FT) shrinks the torque error, and a smaller modelling error eps (an exact
model) gives a smaller slip error.

The bound is about the modelling error the controller does not adapt away, so these runs freeze
the adaptation (Gamma ~ 0): with it running, the adaptive loop removes most of the constant
mismatch and the remaining error is set by the 2 Hz normal-force oscillation instead (see
test_theorems_closed_loop). 2 s runs of the Sec. 3 scenario.
"""

import numpy as np
import pytest
from cases import SLIP_LAWS, VELOCITY_LAWS, run_case

from railslip_control.models.adhesion import AdhesionCurve59
from railslip_control.models.nominal_models import NominalModel

FROZEN = {"gains.gamma": (1e-9, 1e-9, 1e-9), "gains.gamma_harmonic": 0.0}  # all adaptation of theta_f frozen
SHORT = {"duration_s": 2.0}
# The plant's own curves: the controller's model is then exact up to N(t) and the torque lag.
EXACT_MODEL = NominalModel(adhesion=AdhesionCurve59(0.34, 0.096, 2.0), friction_coeff_nm_s_rad=24.0,
                           resistance_linear_n_s_m=180.0, resistance_quadratic_n_s2_m2=7.2)


def _torque_error_rms(traces, law):
    after = traces["t_s"] >= 0.5
    reference = traces["filter_state_nm"] if law in ("theorem3", "theorem6") else traces["t_nd_nm"]
    e = traces["torque_nm"][after] - reference[after]
    return float(np.sqrt(np.mean(e * e)))


@pytest.mark.parametrize("law", SLIP_LAWS + VELOCITY_LAWS)
def test_raising_k_shrinks_the_slip_error(law):
    errors = [run_case(law, controller={**FROZEN, "gains.k": k}, scenario_overrides=SHORT)[1].rms_slip_error
              for k in (100.0, 200.0, 400.0)]
    # each doubling of K at least roughly halves the error (bound eps/K)
    assert errors[1] < 0.6 * errors[0] and errors[2] < 0.6 * errors[1], errors


@pytest.mark.parametrize("law", SLIP_LAWS + VELOCITY_LAWS)
def test_raising_k_t_shrinks_the_torque_error(law):
    errors = []
    for k_t in (100.0, 250.0, 1000.0):
        traces, _, _ = run_case(law, controller={**FROZEN, "gains.k_t": k_t, "gains.k_ft": k_t},
                                scenario_overrides=SHORT)
        errors.append(_torque_error_rms(traces, law))
    assert errors[0] > errors[1] > errors[2], errors


@pytest.mark.parametrize("law", ("theorem3", "theorem6"))
def test_exact_model_gives_smaller_error_than_20_percent_mismatch(law):
    _, mismatched, _ = run_case(law, controller=FROZEN, scenario_overrides=SHORT)
    _, exact, _ = run_case(law, controller=FROZEN, scenario_overrides=SHORT, model=EXACT_MODEL)
    assert exact.rms_slip_error < 0.5 * mismatched.rms_slip_error
