# SPDX-License-Identifier: Apache-2.0
"""docs/contract.md's controller_state row names every field of CONTROLLER_STATE_FIELDS and every
code of status_code, est_status and supervisor_state (the list once stopped at status_code)."""

import re

from cases import REPO

from railslip_control.estimation import kalman
from railslip_control.supervision.readhesion import STATE_CODES
from railslip_msgs_py.contract import names as N


def _row(topic: str) -> str:
    """The topic's row in the first table (the single-axle one; the N-joint table follows)."""
    return next(line for line in (REPO / "docs" / "contract.md").read_text().splitlines()
                if line.startswith(f"| `{topic}` |"))


def test_the_controller_state_row_names_every_field():
    row = _row(N.CONTROLLER_STATE)
    missing = [f for f in N.CONTROLLER_STATE_FIELDS if not re.search(rf"\b{re.escape(f)}\b", row)]
    assert not missing, f"docs/contract.md's controller_state row lacks {missing}"


def test_the_controller_state_row_gives_every_code():
    row = _row(N.CONTROLLER_STATE)
    for name, code in N.STATUS_CODES.items():
        assert f"{code} {name.replace('_', ' ')}" in row, name
    for name, code in STATE_CODES.items():
        assert f"{int(code)} {name}" in row, name
    for name in ("EST_RESET", "EST_RUNNING", "EST_PASS_THROUGH"):
        assert f"{int(getattr(kalman, name))} {name[4:].lower().replace('_', '-')}" in row, name
