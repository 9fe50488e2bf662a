"""Regenerate the golden outputs of tests/pipeline/test_golden.py.

Usage: .venv/bin/python tools/regen_golden.py [CASE ...]

Run it only when the outputs are meant to change (a change of behaviour, not a refactor), with
the code whose outputs are the new reference, and say in the commit why they changed.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.pipeline._golden import CASES, compared, golden_path, run_case


def main(names: list[str]) -> None:
    golden_path("x").parent.mkdir(parents=True, exist_ok=True)
    for name in names or sorted(CASES):
        with tempfile.TemporaryDirectory() as tmp:
            res = compared(run_case(name, Path(tmp)))
        golden_path(name).write_text(json.dumps(res, indent=1, sort_keys=True) + "\n")
        print(
            f"{golden_path(name)}: ground.csv {res['ground.csv'][:12]}, gait.csv "
            f"{str(res['gait.csv'])[:12]}"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
