"""``bedsim plot ...`` (figures to PNG) and ``bedsim report`` (the Markdown report of a
series): reading what ``bedsim collect`` and ``bedsim run`` wrote, and handing it to
`bedsim.plot.figures` and `bedsim.report.table`.

Commands::

    bedsim plot transport SERIES.nc... -o FIG.png     phi against tau* beside the laws (fig. 10)
    bedsim plot sensitivity SERIES.nc... --by restitution|shelter_length -o FIG.png
                                                      one line per value (figs. 11, 12)
    bedsim plot timeseries RUN_DIR -o FIG.png         phi, U_s, h_s and the momentum budget (figs. 6-7)
    bedsim plot trajectory RUN_DIR -o FIG.png         a tracked grain's path (fig. 9)
    bedsim report SERIES.nc... [-o FILE.md]           threshold, slopes, ratios to the laws, sensitivities
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from bedsim.atomic import write_text_atomic
from bedsim.cli_support import check_output_file, reports_errors, say
from bedsim.config.models import BedSpec
from bedsim.errors import BedsimError
from bedsim.laws import TRANSPORT_LAWS

__all__ = ["plot_app", "report_command"]

PAPER_BED_SEED = BedSpec.model_fields["seed"].default
"""The seed of the paper's bed (the built-in default), whose runs the sensitivities use."""

plot_app = typer.Typer(
    help="Draw the figures (PNG) from collected series and run folders; needs bedsim[plot].",
    no_args_is_help=True,
    rich_markup_mode=None,
)

SeriesFiles = Annotated[list[Path], typer.Argument(help="Tables written by bedsim collect (netCDF, or its CSV).")]
OutFile = Annotated[Path, typer.Option("--out", "-o", help="PNG file to write.", show_default=False)]
Overwrite = Annotated[bool, typer.Option("--overwrite", help="Replace an existing output file.")]
Restitution = Annotated[float, typer.Option("--restitution", help="Rn of the series' runs (1).")]
ShelterLength = Annotated[
    float, typer.Option("--shelter-length", help="Wake length of the series' runs (grain diameters).")
]
BedSeed = Annotated[
    list[int] | None,
    typer.Option("--bed-seed", show_default=f"{PAPER_BED_SEED}, the paper bed",
                 help="The bed whose runs the sensitivities compare (its seed); give it again "
                      "for several beds, whose mean each value's phi then is."),
]
RunDir = Annotated[Path, typer.Argument(help="A run folder written by bedsim run.")]


def _bed_seeds(given: list[int] | None) -> list[int]:
    """The --bed-seed values, or the paper bed's seed when none was given."""
    return given or [PAPER_BED_SEED]


def _series(paths: list[Path]):
    from bedsim.sweep.collect import read_series

    return read_series(paths)


def _save(figure, out: Path) -> None:
    from bedsim.plot.figures import save_png

    save_png(figure, out)
    print(out)


@plot_app.command("transport")
@reports_errors
def plot_transport(
    series: SeriesFiles,
    out: OutFile,
    restitution: Restitution = 0.5,
    shelter_length: ShelterLength = 8.0,
    law: Annotated[
        list[str] | None,
        typer.Option("--law", help="A law to draw (repeatable; default: the paper's four and "
                                   "Wong & Parker 2006).", show_default=False),
    ] = None,
    beside: Annotated[
        Path | None,
        typer.Option("--beside", help="Another collected table (e.g. the same series under "
                                      "another collision rule), drawn as open squares.",
                     show_default=False),
    ] = None,
    beside_label: Annotated[
        str, typer.Option("--beside-label", help="Legend entry of the --beside points.")
    ] = "other series",
    overwrite: Overwrite = False,
) -> None:
    """phi against tau* on log-log axes: the model's points (mean and standard error over
    the replicate beds) at one Rn and wake length, and the transport laws as lines;
    with --beside, a second series' points beside them."""
    from bedsim.plot.figures import FIGURE_LAWS, transport_figure
    from bedsim.report.series import series_points

    unknown = [name for name in law or () if name not in TRANSPORT_LAWS]
    if unknown:
        raise BedsimError(f"--law {unknown[0]}: unknown law (known: {', '.join(TRANSPORT_LAWS)})")
    check_output_file(out, overwrite)

    def points_of(paths: list[Path], name: str):
        points = series_points(_series(paths), restitution=restitution, shelter_length=shelter_length)
        if not points:
            raise BedsimError(f"{name}: no run with restitution {restitution:g} "
                              f"and shelter length {shelter_length:g}")
        return points

    points = points_of(series, " ".join(map(str, series)))
    other = points_of([beside], f"--beside {beside}") if beside is not None else None
    _save(transport_figure(points, law or FIGURE_LAWS, beside=other, beside_label=beside_label), out)


@plot_app.command("sensitivity")
@reports_errors
def plot_sensitivity(
    series: SeriesFiles,
    out: OutFile,
    by: Annotated[str, typer.Option("--by", help="The parameter: restitution or shelter_length.")],
    restitution: Restitution = 0.5,
    shelter_length: ShelterLength = 8.0,
    bed_seed: BedSeed = None,
    overwrite: Overwrite = False,
) -> None:
    """phi against tau*, one line per value of --by over one bed (or the mean over the
    beds of several --bed-seed, with its standard error across them: where every value
    was run, over the beds run at every value, as the report compares them), the other
    parameter held at its given value."""
    from bedsim.plot.figures import sensitivity_figure
    from bedsim.report.series import PARAMETERS, sensitivity_lines

    if by not in PARAMETERS:
        raise BedsimError(f"--by {by}: must be one of {', '.join(PARAMETERS)}")
    check_output_file(out, overwrite)
    table = _series(series)
    held = {"restitution": restitution, "shelter_length": shelter_length}
    held.pop(by)
    seeds = _bed_seeds(bed_seed)
    lines = sensitivity_lines(table, by, held, seeds)
    if not lines:
        beds = f"the bed of seed {seeds[0]}" if len(seeds) == 1 else f"the beds of seeds {', '.join(map(str, seeds))}"
        raise BedsimError(f"{' '.join(map(str, series))}: no run over {beds} "
                          f"with {', '.join(f'{k} {v:g}' for k, v in held.items())}")
    _save(sensitivity_figure(lines, by), out)


@plot_app.command("timeseries")
@reports_errors
def plot_timeseries(run_dir: RunDir, out: OutFile, overwrite: Overwrite = False) -> None:
    """A run's phi, saltation-layer velocity and thickness, and the moving grains'
    momentum budget against time, from RUN_DIR/run.nc."""
    from bedsim.output.timeseries import read_time_series
    from bedsim.plot.figures import timeseries_figure

    check_output_file(out, overwrite)
    run = read_time_series(run_dir / "run.nc")
    tau = run.attrs.get("tau_star")
    title = f"Run {run_dir.name}: tau* = {float(tau):.3g}" if tau is not None else None
    _save(timeseries_figure(run, title), out)


@plot_app.command("trajectory")
@reports_errors
def plot_trajectory(
    run_dir: RunDir,
    out: OutFile,
    grain: Annotated[int, typer.Option("--grain", min=0, help="Which tracked grain (0 = first).")] = 0,
    until: Annotated[
        float | None, typer.Option("--until", min=0.0, help="Draw the path up to this time (s); "
                                   "default all of it.", show_default=False)
    ] = None,
    overwrite: Overwrite = False,
) -> None:
    """The path of a tracked grain (height against streamwise distance) from
    RUN_DIR/trajectories.nc, as the saltation scene writes it."""
    from bedsim.output.timeseries import read_time_series
    from bedsim.plot.figures import trajectory_figure

    check_output_file(out, overwrite)
    path = run_dir / "trajectories.nc"
    if not path.exists():
        raise BedsimError(f"{path} does not exist: the run tracked no grain (see [output] "
                          f"trajectory_grains, or the saltation scene)")
    tracks = read_time_series(path)
    if grain >= tracks.sizes["tracked"]:
        raise BedsimError(f"--grain {grain}: {path} tracks {tracks.sizes['tracked']} grains (0 to "
                          f"{tracks.sizes['tracked'] - 1})")
    length_x = tracks.attrs.get("domain_length_x")
    if length_x is None:
        raise BedsimError(f"{path} has no domain_length_x attribute: it was written by an older bedsim")
    _save(trajectory_figure(tracks, float(length_x), grain, until), out)


@reports_errors
def report_command(
    series: SeriesFiles,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Markdown file to write; default stdout.",
                                  show_default=False)
    ] = None,
    restitution: Restitution = 0.5,
    shelter_length: ShelterLength = 8.0,
    bed_seed: BedSeed = None,
    overwrite: Overwrite = False,
) -> None:
    """The Markdown report of collected series: phi against tau* with its error over the
    replicate beds and its ratio to every transport law, where transport starts, the
    high-stress slope, and the sensitivities to Rn and to the wake length."""
    from bedsim.report.table import series_report

    if out is not None:
        check_output_file(out, overwrite)
    try:
        text = series_report(_series(series), restitution=restitution, shelter_length=shelter_length,
                             bed_seed=_bed_seeds(bed_seed))
    except ValueError as error:
        raise BedsimError(f"{' '.join(map(str, series))}: {error}") from None
    if out is None:
        sys.stdout.write(text)
    else:
        write_text_atomic(out, text)
        say(f"bedsim: report written to {out}")
        print(out)
