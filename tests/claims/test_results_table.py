# SPDX-License-Identifier: Apache-2.0
"""docs/results.md's suite table (the first nine scenarios x the 11 suite laws) is what `suite`
prints for those runs, row for row at its printed precision. The runs are deterministic (each
seeded by its scenario file); the table had gone stale for six `_cfb` rows after their configs
changed (2fe089f braking envelope, 9a5f515 peak estimate) without anything noticing."""

from __future__ import annotations

from pathlib import Path

from railslip_sim.evaluation import suite

REPO = Path(__file__).resolve().parents[2]


def _doc_rows() -> list[str]:
    text = (REPO / "docs" / "results.md").read_text()
    start = text.index("| scenario | law | verdict | adhesion utilisation |")
    rows = []
    for line in text[start:].splitlines()[2:]:
        if not line.startswith("| "):
            break
        rows.append(line.strip())
    return rows


def test_the_suite_table_in_results_md_is_what_suite_prints():
    doc = _doc_rows()
    paths = suite.scenarios()[:9]
    assert len(doc) == 9 * len(suite.LAWS), len(doc)
    now = suite.markdown(suite.run_suite(suite.LAWS, paths, jobs=2)).splitlines()[2:]
    assert [r.strip() for r in now] == doc
