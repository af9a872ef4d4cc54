"""The figures (bedsim.plot.figures) and ``bedsim plot`` / ``bedsim report`` end to end:
what is drawn is the data and the laws, PNG files are written whole, and bad input is
refused in one line with nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import numpy as np
import pytest
import xarray as xr
from cli_helpers import assert_one_line_error
from typer.testing import CliRunner

from bedsim.cli import app
from bedsim.laws import TRANSPORT_LAWS
from bedsim.plot.figures import transport_figure, unwrapped
from bedsim.report.series import PHI_FLOOR, series_points
from bedsim.sweep.collect import SERIES_VARIABLES, write_series_netcdf

matplotlib.use("Agg")

runner = CliRunner()
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
PAPER_SEED = 20040615


def invoke(*args: str):
    return runner.invoke(app, list(args))


def assert_ran(result) -> None:
    assert result.exit_code == 0, f"{result.stderr}\n{result.exception!r}"


def series_file(path: Path) -> Path:
    """A collected table as bedsim collect writes it: tau* 0.05 (no transport), 0.1 and
    0.3 over two beds at Rn 0.5, and Rn 0.2 over the paper bed."""
    rows = []
    for tau, phi in ((0.05, 0.0), (0.1, 0.02), (0.3, 0.6)):
        for seed, factor in ((PAPER_SEED, 1.0), (1, 1.2)):
            rows.append({"tau_star": tau, "restitution": 0.5, "bed_seed": seed, "phi_mean": phi * factor})
        rows.append({"tau_star": tau, "restitution": 0.2, "bed_seed": PAPER_SEED, "phi_mean": 0.5 * phi})
    columns = {}
    for variable in SERIES_VARIABLES:
        defaults = {"run_id": "", "shelter_length": 8.0, "seed": 0, "bed_hash": "h", "shear_stress": 0.0}
        column = [row.get(variable.name, defaults.get(variable.name, 1.0)) for row in rows]
        if variable.name == "run_id":
            column = [f"run{k:02d}" for k in range(len(rows))]
        dtype = object if variable.dtype == "str" else variable.dtype
        columns[variable.name] = ("run", np.array(column, dtype=dtype))
    write_series_netcdf(xr.Dataset(columns), path)
    return path


def test_the_transport_figure_draws_the_points_and_the_laws(tmp_path: Path) -> None:
    with xr.open_dataset(series_file(tmp_path / "s.nc")) as series:
        points = series_points(series.load(), restitution=0.5, shelter_length=8.0)
    figure = transport_figure(points, ["meyer_peter_mueller_1948"])
    axes = figure.axes[0]
    law_line = next(line for line in axes.get_lines() if line.get_label() == TRANSPORT_LAWS[
        "meyer_peter_mueller_1948"].name)
    x, y = law_line.get_xdata(), law_line.get_ydata()
    expected = TRANSPORT_LAWS["meyer_peter_mueller_1948"].function(x)
    np.testing.assert_allclose(y[expected > 0], expected[expected > 0])
    assert np.all(np.isnan(y[expected <= 0])), "no transport is not drawn on log axes"
    still = next(line for line in axes.get_lines() if line.get_label().startswith("no transport"))
    assert list(still.get_xdata()) == [0.05] and list(still.get_ydata()) == [PHI_FLOOR]
    moving = [line for line in axes.get_lines() if list(line.get_xdata()) == [0.1, 0.3]]
    assert moving and np.allclose(moving[0].get_ydata(), [0.022, 0.66]), "the mean over the two beds"
    assert axes.get_xscale() == "log" and axes.get_yscale() == "log"


def test_a_second_series_is_drawn_beside_the_first(tmp_path: Path) -> None:
    with xr.open_dataset(series_file(tmp_path / "s.nc")) as series:
        points = series_points(series.load(), restitution=0.5, shelter_length=8.0)
        other = series_points(series.load(), restitution=0.2, shelter_length=8.0)
    axes = transport_figure(points, [], beside=other, beside_label="Rn 0.2").axes[0]
    beside = [line for line in axes.get_lines() if list(line.get_xdata()) == [0.1, 0.3]
              and line.get_marker() == "s"]
    assert beside and np.allclose(beside[0].get_ydata(), [0.01, 0.3]), "the other series' points"
    assert "Rn 0.2" in [text.get_text() for text in axes.get_legend().get_texts()]


def test_unwrapping_undoes_the_periodic_wrap() -> None:
    x = np.linspace(0.0, 0.25, 400)  # 1.25 domain lengths of 0.2 m, in steps under half a length
    np.testing.assert_allclose(unwrapped(x % 0.2, 0.2), x, atol=1e-12)
    assert unwrapped(np.array([]), 0.2).size == 0


def test_plot_and_report_commands_write_their_files(tmp_path: Path) -> None:
    series = series_file(tmp_path / "s.nc")
    for args, name in ((["plot", "transport"], "f10.png"),
                       (["plot", "transport", "--beside", str(series)], "f10b.png"),
                       (["plot", "sensitivity", "--by", "restitution"], "f11.png")):
        result = invoke(*args, str(series), "-o", str(tmp_path / name))
        assert_ran(result)
        assert result.stdout == f"{tmp_path / name}\n"
        assert (tmp_path / name).read_bytes()[:8] == PNG_MAGIC
    result = invoke("report", str(series))
    assert_ran(result)
    assert "Transport starts between τ* = 0.05" in result.stdout
    assert "| 0.1 | 0 | 0.022 | 0.002 (2) |" in result.stdout


def test_sensitivities_over_several_beds_take_the_beds_run_at_every_value(tmp_path: Path) -> None:
    series = series_file(tmp_path / "s.nc")
    one = invoke("report", str(series))
    several = invoke("report", str(series), "--bed-seed", str(PAPER_SEED), "--bed-seed", "1")
    assert_ran(one)
    assert_ran(several)
    heading = f"### Sensitivity to restitution (shelter_length = 8; bed seed {PAPER_SEED})"
    assert heading in one.stdout and heading in several.stdout, "Rn 0.2 was run over the paper bed only"
    assert one.stdout == several.stdout
    figure = tmp_path / "f11.png"
    assert_ran(invoke("plot", "sensitivity", str(series), "--by", "restitution", "--bed-seed", str(PAPER_SEED),
                      "--bed-seed", "1", "-o", str(figure)))
    assert figure.read_bytes()[:8] == PNG_MAGIC


@pytest.mark.parametrize(("args", "fragments"), [
    (["plot", "sensitivity", "{series}", "--by", "density", "-o", "{out}"],
     ("--by density", "restitution, shelter_length")),
    (["plot", "transport", "{series}", "--law", "nobody", "-o", "{out}"], ("--law nobody", "unknown law")),
    (["plot", "transport", "{missing}", "-o", "{out}"], ("does not exist",)),
    (["plot", "transport", "{series}", "--restitution", "0.9", "-o", "{out}"], ("no run with restitution 0.9",)),
    (["plot", "transport", "{series}", "--beside", "{missing}", "-o", "{out}"], ("does not exist",)),
    (["plot", "timeseries", "{folder}", "-o", "{out}"], ("run.nc", "does not exist")),
    (["plot", "trajectory", "{folder}", "-o", "{out}"], ("trajectories.nc", "tracked no grain")),
    (["report", "{config}"], ("not a readable netCDF file",)),
    (["plot", "sensitivity", "{series}", "--by", "restitution", "--bed-seed", "5", "--bed-seed", "6", "-o", "{out}"],
     ("no run over the beds of seeds 5, 6",)),
])
def test_bad_input_is_refused_in_one_line_and_nothing_is_written(tmp_path: Path, args, fragments) -> None:
    names = {"series": series_file(tmp_path / "s.nc"), "missing": tmp_path / "none.nc",
             "out": tmp_path / "out.png", "folder": tmp_path, "config": tmp_path / "c.toml"}
    names["config"].write_text("[run]\n")
    result = invoke(*(a.format(**names) for a in args))
    assert result.exit_code == 2
    assert_one_line_error(result.stderr, *fragments)
    assert not (tmp_path / "out.png").exists()


def test_a_run_is_drawn_as_time_series_and_its_grain_as_a_path(tmp_path: Path, small_bed) -> None:
    config = tmp_path / "hop.toml"
    config.write_text(f'[bed]\npath = {json.dumps(str(small_bed.path))}\n'
                      '[run]\nduration = 0.3\noutput_interval = 0.05\n'
                      '[scene]\nkind = "saltation"\nlayer_velocity = 0.8\ngrain_diameters = [0.004]\n'
                      'trajectory_interval = 0.01\n')
    assert_ran(invoke("run", str(config), "--out", str(tmp_path / "run")))
    with xr.open_dataset(tmp_path / "run" / "trajectories.nc") as tracks:
        assert tracks.attrs["domain_length_x"] == pytest.approx(small_bed.spec.length_x)
    for kind in ("timeseries", "trajectory"):
        out = tmp_path / f"{kind}.png"
        assert_ran(invoke("plot", kind, str(tmp_path / "run"), "-o", str(out)))
        assert out.read_bytes()[:8] == PNG_MAGIC
    result = invoke("plot", "trajectory", str(tmp_path / "run"), "--grain", "1", "-o", str(tmp_path / "x.png"))
    assert result.exit_code == 2
    assert_one_line_error(result.stderr, "--grain 1", "tracks 1 grains")
    exists = invoke("plot", "trajectory", str(tmp_path / "run"), "-o", str(tmp_path / "trajectory.png"))
    assert exists.exit_code == 2, "an existing output is kept without --overwrite"
