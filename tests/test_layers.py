"""The import arrows of vdga point down, and cli/ and tools/ use only public names.

Layers (DESIGN.md, issue 18): the algorithms (ground, gait, geometry, calib, odometry,
impedance) import none of io, sim, viz, pipeline, cli; io, sim, viz and vdga/config.py import
neither pipeline nor cli. The command line and the tools import no ``vdga.<pkg>._module`` of
another package (the names they need are in that package's ``__all__``). Every import
statement counts, also those inside functions and under ``TYPE_CHECKING``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ALGORITHMS = ("ground", "gait", "geometry", "calib", "odometry", "impedance")
ABOVE_ALGORITHMS = ("io", "sim", "viz", "pipeline", "cli")


def imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every import in a file; ``from a import b`` gives ``a.b`` too (``b``
    may be a module)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
            out += [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
    return out


def _files(*parts: str) -> list[Path]:
    p = ROOT.joinpath(*parts)
    return [p] if p.suffix == ".py" else sorted(p.rglob("*.py"))


def _violations(files: list[Path], bad) -> list[str]:
    return [
        f"{f.relative_to(ROOT)}:{line}: {mod}"
        for f in files
        for line, mod in imports(f)
        if bad(mod)
    ]


def _under(mod: str, pkgs) -> bool:
    return any(mod == f"vdga.{p}" or mod.startswith(f"vdga.{p}.") for p in pkgs)


@pytest.mark.parametrize("pkg", ALGORITHMS)
def test_algorithms_import_no_layer_above_them(pkg):
    bad = _violations(_files("vdga", pkg), lambda m: _under(m, ABOVE_ALGORITHMS))
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("where", ["io", "sim", "viz", "config.py"])
def test_io_sim_viz_and_config_import_neither_pipeline_nor_cli(where):
    bad = _violations(_files("vdga", where), lambda m: _under(m, ("pipeline", "cli")))
    assert not bad, "\n".join(bad)


def _private(mod: str, own: str | None = None) -> bool:
    """Whether ``mod`` is (inside) a private module of a vdga package other than ``own``."""
    parts = mod.split(".")
    if parts[0] != "vdga" or len(parts) < 3 or parts[1] == own:
        return False
    return any(p.startswith("_") and not p.startswith("__") for p in parts[2:])


def test_cli_and_tools_import_nothing_private():
    bad = _violations(_files("vdga", "cli"), lambda m: _private(m, own="cli"))
    bad += _violations(_files("tools"), _private)
    assert not bad, "private imports (use the package's public names):\n" + "\n".join(bad)


def test_the_checks_see_an_arrow_back_up_and_a_private_import(tmp_path):
    """The checks above can fail: a file with both kinds of import is caught."""
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from vdga.pipeline._process import _run\n    import vdga.viz\n")
    mods = [m for _, m in imports(f)]
    assert [m for m in mods if _under(m, ABOVE_ALGORITHMS)] == [
        "vdga.pipeline._process",
        "vdga.pipeline._process._run",
        "vdga.viz",
    ]
    assert [m for m in mods if _private(m)] == [
        "vdga.pipeline._process",
        "vdga.pipeline._process._run",
    ]
    assert not _private("vdga.cli._gait", own="cli")
    assert not _private("vdga.pipeline.process_recording")


def test_no_module_of_vdga_is_over_700_lines():
    sizes = {
        str(p.relative_to(ROOT)): len(p.read_text().splitlines())
        for p in sorted((ROOT / "vdga").rglob("*.py"))
    }
    over = {k: n for k, n in sizes.items() if n > 700}
    assert not over, over
