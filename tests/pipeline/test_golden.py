"""Golden outputs: `vdga process` on three short simulated walks gives the committed outputs.

The guard of behaviour-preserving refactors of the orchestration (issue 18): ground.csv
(without ``ms``) and gait.csv must hash to the committed SHA-256, and summary.json (without
its wall times) must equal the committed one; floats are compared to 1e-9 relative, a margin
for the last digits of a platform's BLAS (two runs on the development machine were identical
to the bit). A change of behaviour regenerates the files with ``tools/regen_golden.py``, and
its commit says why.
"""

from __future__ import annotations

import json

import pytest

from tests.pipeline._golden import CASES, compared, golden_path, mismatches, run_case


@pytest.mark.parametrize("name", sorted(CASES))
def test_process_outputs_equal_the_golden_files(name, tmp_path):
    want = json.loads(golden_path(name).read_text())
    got = compared(run_case(name, tmp_path))
    assert got["ground.csv"] == want["ground.csv"], "ground.csv (except ms) changed"
    assert got["gait.csv"] == want["gait.csv"], "gait.csv changed"
    diff = mismatches(got["summary.json"], want["summary.json"], "summary")
    assert not diff, "summary.json changed:\n" + "\n".join(diff[:20])
