"""datasets/REAL.md is what tools/real_report.py computes now from the shared data.

Every row is recomputed once (~25 s: slambook, tum, bouguet, reklab, gatk, ipol with its
conversions and `vdga gait fit|eval`, alzuhiri with its conversion and pose calibration) and
compared cell by cell with the committed file; a stale copy must be caught.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / ".." / "shared" / "data"
sys.path.insert(0, str(ROOT / "tools"))


@pytest.fixture(scope="module")
def fresh(monkeypatch_module):
    if not all((DATA / d).is_dir() for d in ("slambook2_rgbd", "ipol_gait", "alzuhiri_camimu")):
        pytest.skip(f"shared data absent at {DATA.resolve()}")
    import real_report

    return real_report, real_report.compute(real_report.ORDER)


@pytest.fixture(scope="module")
def monkeypatch_module():
    # The loaders' default root is ../shared/data beside the repository; an environment
    # override must not redirect this test.
    mp = pytest.MonkeyPatch()
    mp.delenv("VDGA_SHARED_DATA", raising=False)
    yield mp
    mp.undo()


def test_real_md_is_current(fresh):
    rr, rows = fresh
    assert rr.check(full=True, fresh=rows) == []
    table = rr.table_rows(rr.OUT.read_text())
    assert list(table) == list(rr.ORDER)
    for key, cells in table.items():  # every row filled: measured, reference, command
        assert len(cells) == 4 and all(len(c) > 20 for c in cells[1:]), key
        assert cells[3].startswith(f"`tools/real_report.py --only {key}`")


def test_a_stale_table_is_caught(fresh, tmp_path):
    rr, rows = fresh
    text = rr.OUT.read_text()
    stale = tmp_path / "REAL.md"
    stale.write_text(text.replace("within 0.1 % of the README", "within 0.2 % of the README"))
    assert any(p.startswith("reklab:") for p in rr.check(full=True, fresh=rows, path=stale))
    # --fast checks the slow rows' commands only, yet a changed command is caught.
    stale.write_text(text.replace("--estimator thesis", "--estimator causal"))
    assert any(p.startswith("ipol:") for p in rr.check(full=False, fresh=rows, path=stale))
    stale.write_text("\n".join(ln for ln in text.splitlines() if not ln.startswith("| gatk")))
    assert rr.check(full=True, fresh=rows, path=stale)
