"""The ``bedsim`` command line.

Results go to stdout (a path, TOML, markdown, a text table or one JSON object); progress
and messages for people go to stderr. Every `BedsimError` is reported as
``bedsim: error: <one line>`` on stderr with exit status 2 and no traceback, before
anything is written; usage errors (unknown option, missing argument) also exit with
status 2.

Commands::

    bedsim config check FILE      validate FILE, print its normalised TOML
    bedsim config reference       print the markdown table of every config field
    bedsim settle [CONFIG] [--out PATH] [--overwrite | --resume] [--checkpoint-every S] [--json]
    bedsim run CONFIG [--out DIR] [--overwrite | --resume] [--json]
                                  run a scene over its stored bed, streaming DIR/run.nc
    bedsim sweep SWEEP [--workers N | --scheduler ADDRESS] [--dry-run] [--json]
                                  run every run of a sweep (a base run spec and lists of
                                  values), each into SWEEP-FOLDER/<run id>
    bedsim collect RUN_DIRS|TABLES... -o FILE.nc [--csv FILE.csv] [--strict] [--overwrite]
                                  gather finished runs into one table along "run"
    bedsim converge [CONFIG] [--steps LIST] [--from-run DIR]
                                  error against run time (step ladders, statistics)
    bedsim check stability [--case NAME ...] [--json]
                                  run the stiff and extreme scenes, fail loudly
    bedsim check physics [--check NAME ...] [--json]
                                  grain-scale behaviour beside published relations
    bedsim laws --tau-star VALUES [--law NAME ...] [--json]
                                  tabulate the empirical bedload transport laws
    bedsim plot transport|sensitivity|timeseries|trajectory ... -o FIG.png
                                  draw the figures (see bedsim.cli_plot)
    bedsim report SERIES.nc... [-o FILE.md]
                                  the Markdown report of a collected series
    bedsim plot bed | animate | export vtk ...
                                  the bed itself: plan view, film, ParaView files
                                  (see bedsim.cli_pictures)
"""

from __future__ import annotations

import json
import math
import shlex
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

import bedsim
from bedsim.bed.store import DIAGNOSTIC_PREFIX
from bedsim.cli_pictures import register_picture_commands
from bedsim.cli_plot import plot_app, report_command
from bedsim.cli_support import EXIT_USER_ERROR
from bedsim.cli_support import check_output_file as _check_output_file
from bedsim.cli_support import reports_errors as _reports_errors
from bedsim.cli_support import say as _say
from bedsim.config.io import (
    bed_spec_hash,
    load_config,
    load_run_or_settle_config,
    normalised_toml,
    spec_hash,
)
from bedsim.config.models import SettleConfig
from bedsim.config.reference import config_reference_markdown
from bedsim.config.run_models import BedFileRef
from bedsim.errors import BedFileError, BedsimError
from bedsim.interrupt import stops_cleanly
from bedsim.laws import TRANSPORT_LAWS, evaluate_laws
from bedsim.left_out import left_out_text, meaningful
from bedsim.progress import ProgressBar
from bedsim.run import DEFAULT_CHECKPOINT_EVERY
from bedsim.textformat import json_value, markdown_table

__all__ = ["EXIT_USER_ERROR", "app"]


app = typer.Typer(
    name="bedsim",
    help="Discrete-particle simulator of bedload sediment transport (Heald et al. 2004).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
config_app = typer.Typer(
    help="Check config files and print the config reference.",
    no_args_is_help=True,
    rich_markup_mode=None,
)
app.add_typer(config_app, name="config")
check_app = typer.Typer(
    help="Numerical and physical checks of the engine.",
    no_args_is_help=True,
    rich_markup_mode=None,
)
app.add_typer(check_app, name="check")

EXIT_CHECK_FAILED = 1
"""Exit status when a numerical check fails."""


def _show_version(value: bool) -> None:
    """``--version``: print the bedsim version and stop."""
    if value:
        print(f"bedsim {bedsim.__version__}")
        raise typer.Exit(0)


@app.callback()
def main(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_show_version, is_eager=True, help="Print the version."
        ),
    ] = False,
) -> None:
    """Discrete-particle simulator of bedload sediment transport (Heald et al. 2004)."""


@config_app.command("check")
@_reports_errors
def config_check(
    file: Annotated[Path, typer.Argument(help="TOML config file to validate.")],
) -> None:
    """Validate FILE (a run config if it has a run table such as [flow], else a settle
    config); print its normalised TOML (every field, defaults filled) to stdout."""
    config = load_run_or_settle_config(file)
    sys.stdout.write(normalised_toml(config))
    if isinstance(config.bed, BedFileRef):
        bed = f"bed file {config.bed.path}"
    else:
        bed = f"bed hash {bed_spec_hash(config)}"
    _say(f"bedsim: {file}: valid (spec hash {spec_hash(config)}, {bed})")


@config_app.command("reference")
@_reports_errors
def config_reference(
    run_spec: Annotated[
        bool, typer.Option("--run", help="The run spec (bedsim run) instead of the settle config.")
    ] = False,
) -> None:
    """Print the markdown table of every config field: key, unit, default, allowed values."""
    from bedsim.config.run_models import RunConfig

    sys.stdout.write(config_reference_markdown(RunConfig if run_spec else SettleConfig))


def _plain_number(value: Any) -> float | int | None:
    """A diagnostic as a JSON-safe number (NaN and Inf become null)."""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, int):
        return value
    return json_value(float(value))


def _report(
    path: Path,
    bed_hash: str,
    diagnostics: Mapping[str, Any],
    as_json: bool,
    reused: bool,
) -> None:
    """The result on stdout: the bed file path, or one JSON object with --json (the
    diagnostics that have no meaning for this bed under "left_out", with the reason)."""
    if as_json:
        kept, reasons = meaningful(diagnostics, SUMMARY_DIAGNOSTICS)
        record = {
            "path": str(path),
            "bed_hash": bed_hash,
            "reused": reused,
            "diagnostics": {k: _plain_number(v) for k, v in kept.items()},
        }
        if reasons:
            record["left_out"] = reasons
        print(json.dumps(record, sort_keys=False))
    else:
        print(path)


CheckpointEvery = Annotated[
    float,
    typer.Option("--checkpoint-every", min=0.0,
                 help="Wall seconds between checkpoints; 0: after every output interval (a settle: "
                      "every compiled call of its steps)."),
]
"""The --checkpoint-every option of settle and run."""


def _resume_command(words: list[str], checkpoint_every: float) -> str:
    """The command that resumes the work of ``words`` (a settle or run command line,
    its output named): ``--resume``, and ``--checkpoint-every`` when not the default."""
    words = [*words, "--resume"]
    if checkpoint_every != DEFAULT_CHECKPOINT_EVERY:
        words += ["--checkpoint-every", f"{checkpoint_every:g}"]
    return shlex.join(words)


SUMMARY_DIAGNOSTICS = ("depth_m", "solid_fraction", "n_surface")
"""Settle diagnostics named in the one-line summary on stderr (all are in the file)."""


def _summary(diagnostics: Mapping[str, Any]) -> str:
    """The headline diagnostics as "name = value" pairs for people, then those left out
    for this bed with the reason."""
    diagnostics, reasons = meaningful(diagnostics, SUMMARY_DIAGNOSTICS)
    chosen = [name for name in SUMMARY_DIAGNOSTICS if name in diagnostics]
    if not chosen:
        chosen = [name for name in diagnostics if name != "wall_time_s"][:3]
    shown = ", ".join(
        f"{name} = {diagnostics[name]:.4g}"
        if isinstance(diagnostics[name], float)
        else f"{name} = {diagnostics[name]}"
        for name in chosen
    )
    return "; ".join(part for part in (shown, left_out_text(reasons)) if part)


@app.command()
@_reports_errors
def settle(
    config: Annotated[
        Path | None,
        typer.Argument(
            help="TOML config with [bed] and [fluid]; default: the paper's bed.",
            show_default=False,
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            help="Write the bed here instead of the shared runs/beds/<bed hash>.nc.",
            show_default=False,
        ),
    ] = None,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace an existing --out file.")
    ] = False,
    resume: Annotated[
        bool,
        typer.Option("--resume", help="Continue from the settle checkpoint beside the bed, refusing one that "
                                      "cannot be (without it such a checkpoint is set aside)."),
    ] = False,
    checkpoint_every: CheckpointEvery = DEFAULT_CHECKPOINT_EVERY,
    as_json: Annotated[
        bool,
        typer.Option("--json", help="Print one JSON object (path, bed_hash, diagnostics)."),
    ] = False,
) -> None:
    """Settle a bed of grains under gravity and store it (netCDF) for runs to share.

    Without --out the bed goes to runs/beds/<bed hash>.nc, and a bed already stored there
    for the same [bed] and [fluid] is reused instead of being built again. The settling
    wall time is stored beside the settle diagnostics as wall_time_s (s). A settle
    checkpoint (.<bed file>.settle.npz beside the bed, every --checkpoint-every wall
    seconds and on SIGINT or SIGTERM) lets a stopped settle go on where it stopped; it is
    taken up by settle, run and sweep alike, and removed once the bed is stored.
    """
    from bedsim.run.bedsource import cached_bed, settle_into

    settle_config = load_config(config) if config is not None else SettleConfig()
    bed_hash = bed_spec_hash(settle_config)
    if overwrite and resume:
        raise BedsimError("--overwrite and --resume exclude each other")
    command = ["bedsim", "settle"] + ([str(config)] if config is not None else []) + (
        ["--out", str(out)] if out is not None else [])
    with (stops_cleanly(_resume_command(command, checkpoint_every)),
          ProgressBar("settling", "grains") as progress):
        if out is None:
            stored = cached_bed(settle_config, say=_say, progress=progress, resume=resume,
                                checkpoint_every=checkpoint_every)
            target, bed, built = stored.path, stored.arrays, stored.built
            if not built:
                _say(f"bedsim: bed {bed_hash} is already settled: reusing {target}")
                diagnostics = {key[len(DIAGNOSTIC_PREFIX):]: value for key, value in stored.attributes.items()
                               if key.startswith(DIAGNOSTIC_PREFIX)}
                _report(target, bed_hash, diagnostics, as_json, reused=True)
                return
            diagnostics = stored.diagnostics
        else:
            target = out
            _check_output_file(target, overwrite)
            bed, diagnostics = settle_into(settle_config, target, progress, resume=resume,
                                           checkpoint_every=checkpoint_every, say=_say)
    details = _summary(diagnostics)
    _say(
        f"bedsim: settled {bed.n_grains} grains in {diagnostics['wall_time_s']:.1f} s"
        + (f" ({details})" if details else "")
        + f"; bed {bed_hash} stored in {target}"
    )
    _report(target, bed_hash, diagnostics, as_json, reused=False)


RUN_SUMMARY_FIELDS = ("tau_star", "phi_mean", "phi_stderr", "equilibrium_start_s", "layer_velocity_m_s",
                      "n_mobile", "wall_time_s", "steps", "collisions")
"""What the one-line run summary on stderr shows (everything is in summary.json)."""


@app.command()
@_reports_errors
def run(
    config: Annotated[Path, typer.Argument(help="TOML run spec ([bed], [flow], [run], [scene], ...).")],
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Run folder; default runs/<config hash>.", show_default=False),
    ] = None,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace a run already in the folder.")
    ] = False,
    resume: Annotated[
        bool,
        typer.Option("--resume", help="Continue an unfinished run in the folder from its last "
                                      "checkpoint (a finished one is left as it is)."),
    ] = False,
    checkpoint_every: CheckpointEvery = DEFAULT_CHECKPOINT_EVERY,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the summary as one JSON object on stdout.")
    ] = False,
) -> None:
    """Run a scene over its stored bed (settled first if missing); stream DIR/run.nc.

    Writes DIR/config.toml (the normalised spec), DIR/run.nc (one record per output
    interval, synced as it goes), DIR/trajectories.nc and DIR/snapshots.nc when asked
    for, and DIR/summary.json. Prints the folder (or, with --json, the summary) on
    stdout and a summary for people on stderr.
    """
    from bedsim.config.run_models import RunConfig
    from bedsim.run.folder import run_scene

    run_config = load_config(config, RunConfig)
    folder = out if out is not None else Path("runs") / spec_hash(run_config)
    with (stops_cleanly(_resume_command(["bedsim", "run", str(config), "--out", str(folder)], checkpoint_every)),
          ProgressBar("running", "intervals") as progress,
          ProgressBar("settling", "grains") as bed_progress):
        try:
            summary = run_scene(run_config, folder, overwrite=overwrite, resume=resume,
                                checkpoint_every=checkpoint_every, say=_say, progress=progress,
                                bed_progress=bed_progress, command=shlex.join(["bedsim", *sys.argv[1:]]))
        except BedFileError as error:
            if run_config.settle_config() is not None:
                raise
            raise BedsimError(f"{config}: bed.path = {str(run_config.bed.path)!r}: {error}") from None
    shown = ", ".join(
        f"{name} = {summary[name]:.4g}" if isinstance(summary[name], float) else f"{name} = {summary[name]}"
        for name in RUN_SUMMARY_FIELDS if name in summary
    )
    reasons = {name: reason for name, reason in summary.get("left_out", {}).items() if name in RUN_SUMMARY_FIELDS}
    if reasons:
        shown += "; " + left_out_text(reasons)
    _say(f"bedsim: {summary['scene']} run done in {folder}: {shown}")
    if as_json:
        print(json.dumps({k: _plain_number(v) if isinstance(v, (int, float)) else v
                          for k, v in summary.items()}))
    else:
        print(folder)


SWEEP_RESULT_FIELDS = ("tau_star", "shear_stress_pa", "phi_mean", "phi_stderr", "equilibrium_start_s",
                       "layer_velocity_m_s", "wall_time_s")
"""The summary fields of each run in ``bedsim sweep --json`` (everything is in its summary.json)."""


@app.command("sweep")
@_reports_errors
def sweep_command(
    spec: Annotated[Path, typer.Argument(help="TOML sweep spec: [base] (a run spec) and [sweep] (lists).")],
    workers: Annotated[
        int, typer.Option("--workers", min=1, help="Local processes that run the runs at once.")
    ] = 1,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", metavar="ADDRESS", show_default=False,
                     help="Submit the runs to the dask.distributed scheduler at ADDRESS "
                          "(e.g. tcp://host:8786) instead; needs bedsim[dask]."),
    ] = None,
    dry_run: Annotated[
        bool, typer.Option("--dry-run", help="Print the runs, one JSON object a line; write nothing.")
    ] = False,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one JSON object (out, runs) instead of the folder.")
    ] = False,
) -> None:
    """Run every run of a sweep: the base run spec with each combination of the [sweep]
    lists (tau_star or shear_stress, restitution, shelter_length, seed, time_step,
    bed_seed: each bed seed settles its own bed, the replicates of a transport run).

    Each run goes to SWEEP-FOLDER/<run id> (the id is the hash of its normalised run
    spec; the folder is [sweep] out, default runs/sweep-<sweep hash>), which also holds
    sweep.toml. All runs share one stored bed (one per bed seed). A run that finished is not run again and
    an unfinished one resumes from its checkpoint, so a killed sweep run again finishes
    what is missing. A sweep that adds values to the lists of the sweep in its folder extends
    it, reusing the finished runs; one that holds only some of its runs finishes those;
    any other is refused. A run that fails is reported with its id on stderr and the others
    go on; the sweep then exits with status 2. Prints the sweep folder (or, with --json,
    {"out", "runs": [{"run_id", "status", ...}]}) on stdout.
    """
    from bedsim.config.sweep_models import SweepConfig
    from bedsim.sweep.execute import check_sweep_folder, run_sweep
    from bedsim.sweep.expand import expand, swept_text

    sweep_config = load_config(spec, SweepConfig)
    runs = expand(sweep_config, str(spec))
    folder = sweep_config.folder()
    if scheduler is not None and workers != 1:
        raise BedsimError("--workers and --scheduler exclude each other: the cluster has its own workers")
    if dry_run:
        check_sweep_folder(sweep_config, folder, runs)
        for swept_run in runs:
            print(json.dumps({"run_id": swept_run.run_id, "out_dir": str(swept_run.out_dir),
                              **swept_run.swept, "config": normalised_toml(swept_run.config)}))
        return
    resume_command = ["bedsim", "sweep", str(spec)] + (["--workers", str(workers)] if workers != 1 else []) + (
        ["--scheduler", scheduler] if scheduler is not None else [])
    with stops_cleanly(shlex.join(resume_command)), ProgressBar("settling", "grains") as bed_progress:
        outcomes = run_sweep(sweep_config, runs, workers=workers, scheduler=scheduler, say=_say,
                             bed_progress=bed_progress)
    failed = [outcome for outcome in outcomes if outcome.status == "failed"]
    for outcome in failed:
        shown = swept_text(outcome.run.swept)
        _say(f"bedsim: error: run {outcome.run.run_id}" + (f" ({shown})" if shown else "")
             + f" failed: {outcome.error}")
    counts = {status: sum(o.status == status for o in outcomes) for status in ("done", "reused", "failed")}
    _say(f"bedsim: sweep of {len(outcomes)} runs in {folder}: {counts['done']} run now, "
         f"{counts['reused']} finished before, {counts['failed']} failed")
    if as_json:
        records = []
        for outcome in outcomes:
            record = {"run_id": outcome.run.run_id, "status": outcome.status,
                      "out_dir": str(outcome.run.out_dir), **outcome.run.swept}
            for name in SWEEP_RESULT_FIELDS:
                value = (outcome.summary or {}).get(name)
                record.setdefault(name, None if value is None else _plain_number(value))
            if outcome.error is not None:
                record["error"] = outcome.error
            records.append(record)
        print(json.dumps({"out": str(folder), "runs": records}))
    else:
        print(folder)
    if failed:
        raise typer.Exit(EXIT_USER_ERROR)


@app.command("collect")
@_reports_errors
def collect_command(
    run_dirs: Annotated[
        list[Path], typer.Argument(help="Run folders, sweep folders whose subfolders are runs, or tables "
                                        "collected before (.nc or .csv).")
    ],
    out: Annotated[
        Path, typer.Option("--out", "-o", help="netCDF file of the table.", show_default=False)
    ],
    csv_path: Annotated[
        Path | None,
        typer.Option("--csv", help="Also write the table as CSV here.", show_default=False),
    ] = None,
    strict: Annotated[
        bool, typer.Option("--strict", help="Refuse an unfinished run instead of leaving it out.")
    ] = False,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace existing output files.")
    ] = False,
) -> None:
    """Gather finished runs into one table along a "run" dimension, sorted by tau_star,
    then restitution, shelter_length, seed and bed seed.

    Columns: run_id, tau_star, shear_stress, restitution, shelter_length, seed, bed_seed
    and collision_model (from each run's config.toml), bed_hash, phi_mean, phi_stderr,
    equilibrium_start_s, layer_velocity_m_s, wall_time_s, n_mobile, tau_drag_mobile and
    tau_loss_pairs (from its summary.json). A
    table collected before (netCDF, or the CSV of --csv) adds its rows as they are; a run
    found twice is taken from the first argument that holds it. An unfinished run (no
    summary.json) is left out with a note on stderr, or refused with --strict. Prints
    the files written on stdout.
    """
    from bedsim.sweep.collect import (
        RUN_DIMENSION,
        collect_runs,
        write_series_csv,
        write_series_netcdf,
    )

    targets = [out] if csv_path is None else [out, csv_path]
    if csv_path is not None and csv_path.resolve() == out.resolve():
        raise BedsimError(f"--csv {csv_path} is the --out file: give two files")
    for target in targets:
        _check_output_file(target, overwrite)
    series = collect_runs(run_dirs, strict=strict, say=_say)
    try:
        write_series_netcdf(series, out, command=shlex.join(["bedsim", *sys.argv[1:]]))
        if csv_path is not None:
            write_series_csv(series, csv_path)
    except OSError as error:
        raise BedsimError(f"cannot write {error.filename or out}: {error.strerror or error}") from None
    _say(f"bedsim: collected {series.sizes[RUN_DIMENSION]} runs into {' and '.join(map(str, targets))}")
    for target in targets:
        print(target)


@check_app.command("stability")
@_reports_errors
def check_stability_command(
    case: Annotated[
        list[str] | None,
        typer.Option("--case", help="Run only this case (repeatable); default: every case."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object per case.")] = False,
) -> None:
    """Run the stiff and extreme scenes and check each for NaN/Inf, overlap, tunnelling,
    lost grains, collisions gaining energy, U_s running away and the momentum budget.
    Exit status 1 when any case fails."""
    from bedsim.numerical_checks.stability import CASES, run_case

    known = [c.name for c in CASES]
    unknown = [name for name in case or [] if name not in known]
    if unknown:
        raise BedsimError(f"--case {unknown[0]!r}: must be one of " + ", ".join(repr(n) for n in known))
    failed = 0
    if not as_json:
        print("| case | what | result | wall (s) | grains | tau* | max overlap / d | collisions "
              "| entrainments | halted | jammed deposits | engine's choice |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for chosen in CASES:
        if case and chosen.name not in case:
            continue
        result = run_case(chosen)
        failed += not result.passed
        fig = result.figures
        if as_json:
            print(json.dumps({"case": result.name, "what": result.what, "passed": result.passed,
                              "failures": result.failures, "wall_time_s": result.wall_time_s,
                              **{k: _plain_number(v) for k, v in fig.items()}}), flush=True)
        else:
            verdict = "pass" if result.passed else "FAIL: " + "; ".join(result.failures)
            print(f"| {result.name} | {result.what} | {verdict} | {result.wall_time_s:.1f} "
                  f"| {fig['grains']:.0f} | {fig['tau_star']:.2f} | {fig['max_overlap']:.1e} "
                  f"| {fig['collisions']:.0f} | {fig['entrainments']:.0f} | {fig['halted']:.0f} "
                  f"| {fig['jammed_deposits']:.0f} | {_engine_choice(fig)} |", flush=True)
    if failed:
        _say(f"bedsim: error: {failed} stability case(s) failed")
        raise typer.Exit(EXIT_CHECK_FAILED)


@check_app.command("physics")
@_reports_errors
def check_physics_command(
    check: Annotated[
        list[str] | None,
        typer.Option("--check", help="Run only this check (repeatable): settling, saltation or "
                                     "transport; default: every check."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object per row.")] = False,
) -> None:
    """Set grain-scale behaviour beside published relations (the paper's level-2
    validation): single grains settling, a saltating 4 mm grain (figure 9), and the
    moving grains' velocity and number against tau*. Exit status 1 when a row that can
    fail fails (docs/physics-checks.md)."""
    from bedsim.physics_checks import CHECKS
    from bedsim.physics_checks.rows import TABLE_HEADER, json_record, table_line

    unknown = [name for name in check or [] if name not in CHECKS]
    if unknown:
        raise BedsimError(f"--check {unknown[0]!r}: must be one of " + ", ".join(repr(n) for n in CHECKS))
    if not as_json:
        print(TABLE_HEADER)
    failed = 0
    for name, rows in CHECKS.items():
        if check and name not in check:
            continue
        for row in rows():
            failed += row.failed
            print(json.dumps(json_record(row)) if as_json else table_line(row), flush=True)
    if failed:
        _say(f"bedsim: error: {failed} physics check(s) failed")
        raise typer.Exit(EXIT_CHECK_FAILED)


def _engine_choice(figures: dict) -> str:
    """What the engine chose to stay stable in a stability case, for the table."""
    if figures.get("rest_speed_raised"):
        return f"no sub-steps; rest speed raised to {figures['rest_speed']:.3g} m/s"
    return "none"


def _ladder_table(title: str, rungs, columns) -> str:
    """A markdown table of one convergence ladder."""
    from bedsim.numerical_checks.convergence import fitted_order, observed_orders

    rows = [[f"{rung.time_step:g}", f"{rung.wall_time_s:.3g}", f"{rung.error:.3e}", f"{order:.2f}",
             *(f"{rung.extra[c]:.4g}" for c in columns)]
            for rung, order in zip(rungs, observed_orders(rungs), strict=True)]
    return (f"{title} (fitted order of the error envelope: {fitted_order(rungs):.2f})\n\n"
            + markdown_table(["step (s)", "wall (s)", "error", "observed order", *columns], rows))


def _duration_tables(folders: list[Path]) -> list[str]:
    """The standard error of phi against duration of each finished run in ``folders``
    and, with two or more, across them (replicates); Markdown tables."""
    from bedsim.numerical_checks.convergence import duration_ladder, replicate_duration_ladder
    from bedsim.output.timeseries import read_time_series

    tables, runs = [], []
    for folder in folders:
        series = read_time_series(folder / "run.nc")
        summary_path = folder / "summary.json"
        summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
        interval = float(series.attrs["output_interval"])
        runs.append((series["phi"].values, interval))
        rows = duration_ladder(series["phi"].values, interval, float(summary.get("wall_time_s", math.nan)))
        tables.append(f"Statistics: standard error of phi against duration, {folder} "
                      f"(fitted exponent {rows[-1]['exponent']:.2f}; ideal -0.5)\n\n" + markdown_table(
                          ["duration (s)", "wall (s)", "phi mean", "phi stderr"],
                          [[f"{r['duration_s']:g}", f"{r['wall_time_s']:.3g}", f"{r['phi_mean']:.4g}",
                            f"{r['phi_stderr']:.3g}"] for r in rows]))
    if len(runs) >= 2:
        try:
            rows = replicate_duration_ladder(runs)
        except ValueError as error:
            raise BedsimError(f"--from-run: {error}") from None
        last = rows[-1]
        tables.append(f"Statistics across the {len(runs)} runs: standard error of phi against duration "
                      f"(fitted exponents: batch means {last['batch_stderr_exponent']:.2f}, across runs "
                      f"{last['between_stderr_exponent']:.2f}; ideal -0.5)\n\n" + markdown_table(
                          ["duration (s)", "phi mean", "mean batch-means stderr", "stderr across runs"],
                          [[f"{r['duration_s']:g}", f"{r['phi_mean']:.4g}", f"{r['batch_stderr']:.3g}",
                            f"{r['between_stderr']:.3g}"] for r in rows]))
    return tables


@app.command()
@_reports_errors
def converge(
    config: Annotated[
        Path | None,
        typer.Argument(help="Run spec for the transport ladder (its bed, flow, duration); "
                            "without it only the single-grain ladders run.", show_default=False),
    ] = None,
    steps: Annotated[
        str, typer.Option("--steps", help="Time steps of the transport ladder (s), comma-separated.")
    ] = "0.002,0.001,0.0005",
    from_series: Annotated[
        Path | None,
        typer.Option("--from-series", help="A collected series (bedsim collect) holding runs at several "
                     "time steps over the same beds: phi against the step, each bed paired with itself.",
                     show_default=False),
    ] = None,
    from_run: Annotated[
        list[Path] | None,
        typer.Option("--from-run", help="A finished run folder: standard error of phi against its duration "
                     "(repeatable: replicate runs of one scene add the error across them).",
                     show_default=False),
    ] = None,
) -> None:
    """Error against run time: single-grain ladders (settling; saltation bouncing on the
    plane) against a 10 us reference; with CONFIG, phi over the first 10 ms against a
    31.25 us run, and the transport rate at a ladder of steps beside its standard error;
    replicate beds per step from a collected series; and the standard error of phi
    against a run's duration."""
    from bedsim.numerical_checks.convergence import (
        START_HORIZON,
        START_REFERENCE_STEP,
        single_grain_ladder,
        transport_ladder,
        transport_start_ladder,
    )

    out = [_ladder_table("Settling: one 4 mm grain, 0.512 s in still water; error of its height (m)",
                         single_grain_ladder("settling"), ["velocity_error_m_s"]),
           _ladder_table("Saltation: one 4 mm grain at 0.8 m/s bouncing on the plane, 0.128 s; "
                         "position error (m)", single_grain_ladder("saltation"), ["velocity_error_m_s"])]
    if config is not None:
        from bedsim.config.run_models import RunConfig
        from bedsim.run.bedsource import obtain_bed

        run_config = load_config(config, RunConfig)
        try:
            ladder = sorted({float(v) for v in steps.split(",")}, reverse=True)
        except ValueError:
            raise BedsimError(f"--steps {steps!r}: must be comma-separated numbers (s)") from None
        if not ladder or min(ladder) <= 0 or max(ladder) > 0.01:
            raise BedsimError(f"--steps {steps!r}: each step must be > 0 and <= 0.01 (s)")
        bed = obtain_bed(run_config, say=_say)
        out.append(_ladder_table(f"Transport start: {config}, phi over the first {1e3 * START_HORIZON:g} ms "
                                 f"from the bed at rest, against a run at {1e6 * START_REFERENCE_STEP:g} us",
                                 transport_start_ladder(run_config, bed), ["phi", "phi_reference"]))
        out.append(_ladder_table(f"Transport: {config}, phi against the finest step",
                                 transport_ladder(run_config, ladder, bed), ["phi_mean", "phi_stderr"]))
    if from_series is not None:
        out.append(_step_table_from(from_series))
    if from_run:
        out += _duration_tables(from_run)
    sys.stdout.write("\n".join(out))


def _step_table_from(path: Path) -> str:
    """The paired step study of the collected series at ``path`` (Markdown)."""
    from bedsim.report.table import step_section
    from bedsim.sweep.collect import read_series

    section = step_section(read_series([path]))
    if section is None:
        raise BedsimError(f"{path}: --from-series needs runs at two or more time steps over the same beds")
    return section


MAX_TAU_STAR_COUNT = 100_000
"""Most Shields stresses one ``bedsim laws`` call evaluates (list entries or range count)."""


def _tau_star_entry(entry: str, option_text: str, role: str = "", minimum: str = ">= 0") -> float:
    """One Shields stress [-] parsed from `entry`, a piece of the ``--tau-star`` text.

    role: what the entry is, for the message ("range start"); empty for a list entry.
    minimum: ">= 0", or "> 0" for the ends of a log-spaced range.
    Raises BedsimError naming the option, its text and the entry unless the value is a
    finite number meeting `minimum`.
    """
    shown = entry.strip()
    where = f"--tau-star {option_text!r}: " + (f"{role} " if role else "")
    if not shown:
        raise BedsimError(where + ("is empty" if role else "has an empty entry"))
    if shown == option_text.strip():
        where = f"--tau-star {option_text!r}: "
    else:
        where += f"{shown} "
    try:
        value = float(shown)
    except ValueError:
        raise BedsimError(where + "is not a number") from None
    if not math.isfinite(value) or value < 0.0 or (minimum == "> 0" and value == 0.0):
        raise BedsimError(where + f"must be finite and {minimum}")
    return value


def _parse_tau_star(text: str) -> np.ndarray:
    """Shields stresses [-] from ``--tau-star``: float64 (n,), finite and >= 0.

    text: a comma-separated list ("0.05,0.1,0.5"), or "start:stop:count" for count
        values from start to stop (both included) evenly spaced in log(tau_star); a
        range needs start and stop > 0 and an integer count >= 2.
    """
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise BedsimError(
                f"--tau-star {text!r}: a range is start:stop:count (got {len(parts)} parts)"
            )
        start = _tau_star_entry(parts[0], text, "range start", "> 0")
        stop = _tau_star_entry(parts[1], text, "range stop", "> 0")
        try:
            count = int(parts[2])
        except ValueError:
            count = 0
        if not 2 <= count <= MAX_TAU_STAR_COUNT:
            raise BedsimError(
                f"--tau-star {text!r}: range count {parts[2].strip()} must be an integer "
                f"from 2 to {MAX_TAU_STAR_COUNT}"
            )
        return np.geomspace(start, stop, count)
    entries = text.split(",")
    if len(entries) > MAX_TAU_STAR_COUNT:
        raise BedsimError(
            f"--tau-star: {len(entries)} values given, at most {MAX_TAU_STAR_COUNT} allowed"
        )
    return np.array([_tau_star_entry(entry, text) for entry in entries], dtype=np.float64)


def _selected_laws(names: list[str] | None) -> list[str]:
    """Registry keys chosen with ``--law`` (all, in registry order, when none given)."""
    if not names:
        return list(TRANSPORT_LAWS)
    unknown = [name for name in names if name not in TRANSPORT_LAWS]
    if unknown:
        raise BedsimError(
            f"--law {', '.join(map(repr, unknown))}: unknown transport law; "
            f"allowed: {', '.join(TRANSPORT_LAWS)}"
        )
    return list(dict.fromkeys(names))


def _laws_table(shields_stress: np.ndarray, transport: Mapping[str, np.ndarray]) -> str:
    """A right-aligned text table: a header row, then tau_star and phi (4 s.f.) per row."""
    columns = [["tau_star", *(f"{value:.6g}" for value in shields_stress)]]
    columns += [[name, *(f"{value:.4g}" for value in phi)] for name, phi in transport.items()]
    widths = [max(len(cell) for cell in column) for column in columns]
    rows = zip(*columns, strict=True)
    return "".join(
        "  ".join(cell.rjust(width) for cell, width in zip(row, widths, strict=True)) + "\n"
        for row in rows
    )


@app.command()
@_reports_errors
def laws(
    tau_star: Annotated[
        str,
        typer.Option(
            "--tau-star",
            metavar="VALUES",
            help=(
                "Shields stresses: a comma-separated list (0.05,0.1,0.5) or "
                "start:stop:count, count values log-spaced from start to stop."
            ),
            show_default=False,
        ),
    ],
    law: Annotated[
        list[str] | None,
        typer.Option(
            "--law",
            metavar="NAME",
            help="A law to evaluate, by registry key (repeatable); default: every law.",
            show_default=False,
        ),
    ] = None,
    as_json: Annotated[
        bool,
        typer.Option("--json", help="Print one JSON object (tau_star, phi, laws)."),
    ] = False,
) -> None:
    """Tabulate the empirical bedload transport laws phi(tau_star).

    tau_star = tau_0 / ((rho_s - rho_f) g d) is the Shields stress and
    phi = q_b / sqrt((s - 1) g d**3) the Einstein transport number, both dimensionless;
    each law uses its default constants. The table has one row per tau_star and one
    column per law; --json prints {"tau_star": [...], "phi": {law: [...]},
    "laws": {law: {"reference", "critical_shields", "validity"}}} instead.
    """
    names = _selected_laws(law)
    shields_stress = _parse_tau_star(tau_star)
    transport = evaluate_laws(shields_stress, names)
    if as_json:
        record = {
            "tau_star": [_plain_number(value) for value in shields_stress],
            "phi": {
                name: [_plain_number(value) for value in phi] for name, phi in transport.items()
            },
            "laws": {
                name: {
                    "reference": TRANSPORT_LAWS[name].reference,
                    "critical_shields": TRANSPORT_LAWS[name].critical_shields,
                    "validity": TRANSPORT_LAWS[name].validity,
                }
                for name in names
            },
        }
        print(json.dumps(record, allow_nan=False))
    else:
        sys.stdout.write(_laws_table(shields_stress, transport))


app.command("report")(report_command)
app.add_typer(plot_app, name="plot")
register_picture_commands(app)
