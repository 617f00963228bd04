"""``demo-rl maps``: list, show and check maze maps."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from demo_rl.cli.checks import output_picture
from demo_rl.cli.options import DEFAULT_VEHICLE, VehicleOption, VehicleOrAllOption

if TYPE_CHECKING:
    from demo_rl.planning.lower_bound import BoundBreakdown

app = typer.Typer(help="List, draw and check maze maps.", no_args_is_help=True)


@app.command("list")
def list_maps() -> None:
    """List the built-in maps."""
    from demo_rl.maps.builtin import BUILTIN_NAMES, TEST_MAPS, builtin_map

    rows = []
    for name in BUILTIN_NAMES:
        m = builtin_map(name)
        role = "test" if name in TEST_MAPS else "validation"
        rows.append((name, f"{m.width:g}×{m.height:g} m", f"{len(m.obstacles)} obstacles", f"[{role}]", m.description))
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    for row in rows:
        name, size, obstacles, role, description = row
        typer.echo(
            f"{name:<{widths[0]}}  {size:<{widths[1]}}  {obstacles:>{widths[2]}}  {role:<{widths[3]}}  {description}"
        )


@app.command("show")
def show(
    map_spec: Annotated[str, typer.Argument(metavar="NAME|FILE", help="Built-in map name (A–E) or map JSON file.")],
    out: Annotated[
        Path, typer.Option("--out", metavar="FILE.png", help="PNG file to write (its full path is printed).")
    ] = Path("map.png"),
    vehicle: VehicleOption = DEFAULT_VEHICLE,
) -> None:
    """Draw a map with its obstacles, start, goal and the vehicle's planned checkpoints to a PNG file."""
    from demo_rl.maps.builtin import resolve_map
    from demo_rl.maps.checks import check_map
    from demo_rl.maps.plot import save_map_picture
    from demo_rl.vehicles import spec_for

    spec_for(vehicle)
    output_picture("--out", out)
    m = resolve_map(map_spec)
    check_map(m, (vehicle,), source=map_spec)
    replaced = " (replacing the file there)" if out.exists() else ""
    p = save_map_picture(m, out, vehicle)
    typer.echo(f"wrote map {m.name} with the {vehicle}'s checkpoints to {p.resolve()}{replaced}")


@app.command("check")
def check(
    file: Annotated[str, typer.Argument(metavar="FILE", help="Map JSON file (or a built-in name).")],
    vehicle: VehicleOrAllOption = "all",
) -> None:
    """Validate a map file: prints OK, or the problem and exits 1."""
    from demo_rl.maps.checks import check_map_file
    from demo_rl.vehicles import VEHICLES, spec_for

    vehicles = VEHICLES if vehicle == "all" else (spec_for(vehicle) and vehicle,)
    m = check_map_file(file, tuple(str(v) for v in vehicles))
    typer.echo(f"OK: {m.name}, {m.width:g}×{m.height:g} m, {len(m.obstacles)} obstacles")


@app.command("reference")
def reference(
    map_spec: Annotated[str, typer.Argument(metavar="NAME|FILE", help="Built-in map name (A–E) or map JSON file.")],
    vehicle: VehicleOption = DEFAULT_VEHICLE,
    plot: Annotated[
        Path | None,
        typer.Option("--plot", metavar="FILE.png", help="PNG file to draw the reference in.", show_default=False),
    ] = None,
    rebuild: Annotated[bool, typer.Option("--rebuild", help="Solve again even if a cached reference exists.")] = False,
) -> None:
    """Print (and draw) a map's reference: the near-time-optimal trajectory, tracked in the env, with the bounds."""
    from demo_rl.maps.builtin import resolve_map
    from demo_rl.maps.checks import check_map
    from demo_rl.planning.lower_bound import bound_breakdown
    from demo_rl.reference.build import reference_for

    output_picture("--plot", plot)
    m = resolve_map(map_spec)
    check_map(m, (vehicle,), source=map_spec)
    ref = reference_for(m, vehicle, use_cache=not rebuild)
    if rebuild:
        from demo_rl.reference.cache import store

        store(ref)
    typer.echo(ref.summary())
    typer.echo(bound_line(bound_breakdown(m, vehicle)))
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
            title=f"map {m.name} · {vehicle} · reference {t} ({ref.method}); line planned, dashed tracked",
        )
        typer.echo(f"wrote {p}")


def bound_line(b: BoundBreakdown) -> str:
    """The lower bound as ``maps reference`` prints it: the larger part, less the discretisation allowance, so
    that the bound never reads as smaller than the part it comes from without a reason given."""
    from demo_rl.planning.lower_bound import STEP_ALLOWANCE

    larger = "turnaround" if b.turnaround_s > b.path_s else "path"
    return (
        f"lower bound {b.bound_s:.2f} s: the {larger} bound less {STEP_ALLOWANCE * 1000:.0f} ms for the env's "
        f"discrete steps (path {b.path_s:.2f} s, turnaround {b.turnaround_s:.2f} s; "
        f"full throttle on the shortest path {b.straight_s:.2f} s)"
    )
