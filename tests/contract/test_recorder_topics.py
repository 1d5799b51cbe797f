# SPDX-License-Identifier: Apache-2.0
"""The recorder's default topics are every topic of the contract: a run with drive_state inputs or
a traction_demand topic records its inputs, so evaluate and rerun can use the bag."""

import re

from cases import REPO

from railslip_msgs_py.bag.node_parameters import DEFAULT_TOPICS
from railslip_msgs_py.contract import names as N


def test_names_topics_lists_every_topic_constant():
    source = (REPO / "railslip_msgs_py" / "contract" / "names.py").read_text()
    declared = re.findall(r'^[A-Z_]+ = "([^"]+)"  # \w+_msgs/', source, re.M)
    assert len(declared) >= 12
    assert sorted(declared) == sorted(N.TOPICS)


def test_the_recorder_records_every_topic_by_default():
    missing = [t for t in N.TOPICS if t not in DEFAULT_TOPICS]
    assert not missing, f"the recorder's default topics lack {missing}"
    assert N.DRIVE_STATE in DEFAULT_TOPICS and N.TRACTION_DEMAND in DEFAULT_TOPICS
