"""Gathering finished runs into one table along a ``run`` dimension (``bedsim collect``).

Each run folder gives one row: its id (the hash of its config.toml), the swept values
read from config.toml, and the results read from summary.json. A folder without a
summary.json holds an unfinished run. The table is sorted by tau_star, then
restitution, shelter length, seed and bed seed, and written as netCDF (CF attributes) or CSV.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import netCDF4
import numpy as np
import xarray as xr

import bedsim
from bedsim.atomic import atomic_output, write_text_atomic
from bedsim.config.io import load_config, spec_hash
from bedsim.config.run_models import RunConfig
from bedsim.errors import BedsimError
from bedsim.output.timeseries import history_entry

__all__ = ["SeriesVariable", "SERIES_VARIABLES", "SORT_ORDER", "RUN_DIMENSION", "find_run_folders",
           "collect_runs", "write_series_netcdf", "write_series_csv", "read_series"]

RUN_DIMENSION = "run"
"""The dimension of the collected table: one entry per run."""

SORT_ORDER = ("tau_star", "restitution", "shelter_length", "time_step", "seed", "bed_seed", "run_id")
"""The rows' order: by tau_star, then restitution, shelter length, time step, seed, bed seed
(and run id)."""

LATER_COLUMNS = ("time_step",)
"""Columns a table collected by an earlier bedsim lacks; such a table is read without
them (a series without time_step was run at one step)."""

Say = Callable[[str], None]


@dataclass(frozen=True)
class SeriesVariable:
    """One column of the collected table.

    units: a UDUNITS string ("1" when dimensionless), None for the run id (a string);
    dtype: "str", "f8" or "i8"; read: the column's value for a run, from its config
    and its summary (missing numbers as None).
    """

    name: str
    units: str | None
    long_name: str
    dtype: str
    read: Callable[[RunConfig, dict[str, Any]], Any]


def _flow_value(name: str, summary_key: str) -> Callable[[RunConfig, dict[str, Any]], Any]:
    """A flow stress as the config gives it, else as the run converted it (summary)."""
    return lambda config, summary: (getattr(config.flow, name) if getattr(config.flow, name) is not None
                                    else summary.get(summary_key))


def _result(key: str) -> Callable[[RunConfig, dict[str, Any]], Any]:
    """A result from summary.json."""
    return lambda config, summary: summary.get(key)


SERIES_VARIABLES: tuple[SeriesVariable, ...] = (
    SeriesVariable("run_id", None, "run id: hash of the normalised run spec", "str",
                   lambda config, summary: spec_hash(config)),
    SeriesVariable("tau_star", "1", "Shields number of the bed shear stress", "f8",
                   _flow_value("tau_star", "tau_star")),
    SeriesVariable("shear_stress", "Pa", "bed shear stress", "f8",
                   _flow_value("shear_stress", "shear_stress_pa")),
    SeriesVariable("restitution", "1", "restitution coefficient of grain collisions", "f8",
                   lambda config, summary: config.collisions.restitution),
    SeriesVariable("shelter_length", "1", "wake cone length in grain diameters", "f8",
                   lambda config, summary: config.shelter.length),
    SeriesVariable("time_step", "s", "integration time step", "f8",
                   lambda config, summary: config.run.time_step),
    SeriesVariable("seed", "1", "seed of the random generator of the run", "i8",
                   lambda config, summary: config.run.seed),
    SeriesVariable("bed_seed", "1", "seed of the settled bed (-1: a bed file named by its hash)", "i8",
                   lambda config, summary: getattr(config.bed, "seed", -1)),
    SeriesVariable("bed_hash", None, "content hash of the settled bed's spec", "str",
                   lambda config, summary: summary.get("bed_hash", "")),
    SeriesVariable("phi_mean", "1", "dimensionless bedload transport rate, mean over equilibrium",
                   "f8", _result("phi_mean")),
    SeriesVariable("phi_stderr", "1", "standard error of phi_mean (batch means)", "f8",
                   _result("phi_stderr")),
    SeriesVariable("equilibrium_start_s", "s", "time at which equilibrium starts", "f8",
                   _result("equilibrium_start_s")),
    SeriesVariable("layer_velocity_m_s", "m s-1", "saltation-layer velocity, mean over equilibrium",
                   "f8", _result("layer_velocity_m_s")),
    SeriesVariable("wall_time_s", "s", "wall-clock time of the run", "f8", _result("wall_time_s")),
)
"""Every column of the collected table, in file order."""


def find_run_folders(paths: Iterable[Path]) -> Iterator[Path]:
    """The run folders named by ``paths``: each a run folder (it holds a config.toml) or
    a sweep folder, whose subfolders holding a config.toml are taken in name order."""
    for path in paths:
        if not path.exists():
            raise BedsimError(f"{path} does not exist")
        if not path.is_dir():
            raise BedsimError(f"{path} is not a folder: give run folders or sweep folders")
        if (path / "config.toml").exists():
            yield path
            continue
        runs = sorted(sub for sub in path.iterdir() if (sub / "config.toml").is_file())
        if not runs:
            raise BedsimError(f"{path} is neither a run folder (no config.toml) nor a sweep folder "
                              f"(no run folders in it)")
        yield from runs


def _read_summary(folder: Path, config: RunConfig) -> dict[str, Any]:
    """The summary.json of the finished run in ``folder``, checked to be of ``config``."""
    path = folder / "summary.json"
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise BedsimError(f"{path}: not a readable run summary ({error})") from None
    if not isinstance(summary, dict) or summary.get("config_hash") != spec_hash(config):
        raise BedsimError(f"{path}: not the summary of the run in {folder / 'config.toml'} "
                          f"(config hash {spec_hash(config)})")
    return summary


def _number(value: Any) -> float:
    """A summary number as a float (a missing one as NaN)."""
    return math.nan if value is None else float(value)


def collect_runs(paths: Iterable[Path], *, strict: bool = False, say: Say = lambda _: None) -> xr.Dataset:
    """One dataset along ``run`` of the finished runs in ``paths`` (run or sweep folders).

    An unfinished run (no summary.json) is left out with a note through ``say``, or
    refused (BedsimError) when ``strict``. A folder named twice is taken once; a run
    found in two folders (the same config run twice) is taken from the first.
    """
    rows: list[dict[str, Any]] = []
    seen_folders: set[Path] = set()
    first_folder: dict[str, Path] = {}
    for folder in find_run_folders(paths):
        if folder.resolve() in seen_folders:
            continue
        seen_folders.add(folder.resolve())
        config = load_config(folder / "config.toml", RunConfig)
        run_id = spec_hash(config)
        if not (folder / "summary.json").exists():
            if strict:
                raise BedsimError(f"{folder}: unfinished run (no summary.json): finish it, "
                                  f"or leave out --strict to skip it")
            say(f"bedsim: {folder}: unfinished run (no summary.json): left out")
            continue
        if run_id in first_folder:
            say(f"bedsim: {folder}: run {run_id} is already collected from {first_folder[run_id]}: left out")
            continue
        first_folder[run_id] = folder
        summary = _read_summary(folder, config)
        rows.append({v.name: v.read(config, summary) for v in SERIES_VARIABLES})
    if not rows:
        raise BedsimError("no finished run to collect")
    rows.sort(key=lambda row: tuple(row[k] if k == "run_id" else _number(row[k]) for k in SORT_ORDER))
    data = {}
    for variable in SERIES_VARIABLES:
        column = [row[variable.name] for row in rows]
        if variable.dtype == "str":
            values = np.array(column, dtype=object)
        elif variable.dtype == "i8":
            values = np.array(column, dtype=np.int64)
        else:
            values = np.array([_number(value) for value in column], dtype=np.float64)
        attrs = {"long_name": variable.long_name}
        if variable.units is not None:
            attrs["units"] = variable.units
        data[variable.name] = xr.Variable((RUN_DIMENSION,), values, attrs)
    return xr.Dataset(data)


def _source() -> str:
    """The ``source`` attribute: bedsim's version and the libraries that wrote the file."""
    return (f"bedsim {bedsim.__version__}; xarray {xr.__version__}; netCDF4 {netCDF4.__version__}; "
            f"numpy {np.__version__}")


def write_series_netcdf(series: xr.Dataset, path: Path, command: str | None = None) -> None:
    """Write the collected table to netCDF-4 file ``path`` atomically, with CF attributes."""
    dataset = series.assign_attrs(Conventions="CF-1.10", title="bedsim transport series",
                                  source=_source(), history=history_entry(command))
    with atomic_output(path) as temporary:
        dataset.to_netcdf(temporary, format="NETCDF4", engine="netcdf4")


def _csv_cell(value: Any) -> str:
    """One CSV cell: numbers written so that they read back exactly."""
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def write_series_csv(series: xr.Dataset, path: Path) -> None:
    """Write the collected table to CSV file ``path`` atomically: a header row (the
    variable names), then one row per run."""
    names = [v.name for v in SERIES_VARIABLES]
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(names)
    for k in range(series.sizes[RUN_DIMENSION]):
        writer.writerow([_csv_cell(series[name].values[k]) for name in names])
    write_text_atomic(path, text.getvalue())


def read_series(paths: Iterable[Path]) -> xr.Dataset:
    """The collected tables in netCDF files ``paths`` (written by `write_series_netcdf`)
    as one table along ``run``; a run found in two files is taken once. BedsimError (one
    line naming the file) for a missing file or one that is not such a table."""
    tables = []
    for path in paths:
        if not Path(path).is_file():
            raise BedsimError(f"series {path} does not exist")
        try:
            with xr.open_dataset(path, engine="netcdf4") as opened:
                table = opened.load()
        except (OSError, ValueError, RuntimeError) as error:
            raise BedsimError(f"series {path} is not a readable netCDF file ({error})") from None
        missing = [v.name for v in SERIES_VARIABLES if v.name not in table and v.name not in LATER_COLUMNS]
        if RUN_DIMENSION not in table.dims or missing:
            raise BedsimError(f"series {path} is not a table written by bedsim collect "
                              f"(missing: {', '.join(missing) or RUN_DIMENSION})")
        tables.append(table[[v.name for v in SERIES_VARIABLES if v.name in table]])
    if not tables:
        raise BedsimError("no series file given")
    series = xr.concat(tables, dim=RUN_DIMENSION)
    _, first = np.unique(series["run_id"].values.astype(str), return_index=True)
    return series.isel({RUN_DIMENSION: np.sort(first)})
