"""``demo-rl maps``: list, show and check maze maps."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from demo_rl.cli.choices import Vehicle, VehicleOrAll

app = typer.Typer(help="List, draw and check maze maps.", no_args_is_help=True)


@app.command("list")
def list_maps() -> None:
    """List the built-in maps."""
    from demo_rl.maps.builtin import BUILTIN_NAMES, TEST_MAPS, builtin_map

    for name in BUILTIN_NAMES:
        m = builtin_map(name)
        role = "test" if name in TEST_MAPS else "validation"
        typer.echo(f"{name}  {m.width:g}×{m.height:g} m  {len(m.obstacles):3d} obstacles  [{role}]  {m.description}")


@app.command("show")
def show(
    map_spec: Annotated[str, typer.Argument(metavar="NAME|FILE", help="Built-in map name (A–E) or map JSON file.")],
    out: Annotated[Path, typer.Option("--out", help="PNG file to write.")] = Path("map.png"),
    vehicle: Annotated[Vehicle, typer.Option(help="Vehicle whose checkpoints to draw.")] = Vehicle.car,
) -> None:
    """Draw a map with its obstacles, start, goal and planned checkpoints."""
    from demo_rl.maps.builtin import resolve_map
    from demo_rl.maps.checks import check_map
    from demo_rl.maps.plot import save_map_picture
    from demo_rl.vehicles import spec_for

    spec_for(vehicle.value)
    m = resolve_map(map_spec)
    check_map(m, (vehicle.value,), source=map_spec)
    p = save_map_picture(m, out, vehicle.value)
    typer.echo(f"wrote {p}")


@app.command("check")
def check(
    file: Annotated[str, typer.Argument(metavar="FILE", help="Map JSON file (or a built-in name).")],
    vehicle: Annotated[VehicleOrAll, typer.Option(help="Vehicle to check for, or both.")] = VehicleOrAll.all,
) -> None:
    """Validate a map file: prints OK, or the problem and exits 1."""
    from demo_rl.maps.checks import check_map_file
    from demo_rl.vehicles import VEHICLES, spec_for

    vehicles = VEHICLES if vehicle == "all" else (spec_for(vehicle.value) and vehicle.value,)
    m = check_map_file(file, tuple(str(v) for v in vehicles))
    typer.echo(f"OK: {m.name}, {m.width:g}×{m.height:g} m, {len(m.obstacles)} obstacles")


@app.command("reference")
def reference(
    map_spec: Annotated[str, typer.Argument(metavar="NAME|FILE", help="Built-in map name (A–E) or map JSON file.")],
    vehicle: Annotated[Vehicle, typer.Option(help="Vehicle.")] = Vehicle.car,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="PNG file to draw the reference in.", show_default=False)
    ] = None,
    rebuild: Annotated[bool, typer.Option("--rebuild", help="Solve again even if a cached reference exists.")] = False,
) -> None:
    """Print (and draw) a map's reference: the near-time-optimal trajectory, tracked in the env, with the bounds."""
    from demo_rl.maps.builtin import resolve_map
    from demo_rl.maps.checks import check_map
    from demo_rl.planning.lower_bound import bound_breakdown
    from demo_rl.reference.build import reference_for

    m = resolve_map(map_spec)
    check_map(m, (vehicle.value,), source=map_spec)
    ref = reference_for(m, vehicle.value, use_cache=not rebuild)
    if rebuild:
        from demo_rl.reference.cache import store

        store(ref)
    b = bound_breakdown(m, vehicle.value)
    typer.echo(ref.summary())
    typer.echo(
        f"lower bound {b.bound_s:.2f} s (path {b.path_s:.2f} s, turnaround {b.turnaround_s:.2f} s; "
        f"full throttle on the shortest path {b.straight_s:.2f} s)"
    )
    if plot is not None:
        import numpy as np

        from demo_rl.evaluate.plots import plot_path

        pts = ref.tracked
        t = "DNF" if ref.reference_s is None else f"{ref.reference_s:.2f} s"
        p = plot_path(
            plot,
            m,
            ref.points,
            np.sign(np.diff(ref.speed)),
            reference=pts,
            title=f"map {m.name} · {vehicle.value} · reference {t} ({ref.method}); line planned, dashed tracked",
        )
        typer.echo(f"wrote {p}")
