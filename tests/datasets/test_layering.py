"""vdga.datasets is io-level: algorithms never import it; the top-level datasets/ folder is
docs and recipes, not a package (it would shadow other libraries' `datasets`)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ALGORITHMS = ("ground", "gait", "geometry", "calib", "odometry", "impedance")


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_algorithms_do_not_import_the_loaders():
    offenders = [
        str(p.relative_to(ROOT))
        for pkg in ALGORITHMS
        for p in sorted((ROOT / "vdga" / pkg).glob("*.py"))
        if any(n == "vdga.datasets" or n.startswith("vdga.datasets.") for n in _imports(p))
    ]
    assert offenders == []
    # ... and the loaders reach algorithms only for types (geometry), never the reverse.
    used = set().union(*(_imports(p) for p in (ROOT / "vdga" / "datasets").glob("*.py")))
    assert not {n for n in used if n.split(".")[:2] in (["vdga", "pipeline"], ["vdga", "viz"])}


def test_top_level_datasets_folder_is_not_a_package():
    assert (ROOT / "datasets" / "README.md").is_file()
    assert not (ROOT / "datasets" / "__init__.py").exists()
