"""`vdga simulate walk|calibration|static`: the sub-app; each command lives in its own module."""

from __future__ import annotations

import typer

simulate_app = typer.Typer(
    help="Simulate recordings with ground truth (same bag format as the real device).\n\n"
    "Example: vdga simulate walk -o walk.bag --terrain hallway --seed 1",
    no_args_is_help=True,
)


def register(app: typer.Typer) -> None:
    """Add `vdga simulate ...` to the `vdga` app."""
    from vdga.cli import _simulate_calibration, _simulate_static, _simulate_walk

    _simulate_walk.register(simulate_app)
    _simulate_calibration.register(simulate_app)
    _simulate_static.register(simulate_app)
    app.add_typer(simulate_app, name="simulate")
