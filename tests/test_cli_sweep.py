"""`bedsim sweep` and `bedsim collect` end to end over the small bed: the dry run, the
sweep folder, local workers and a dask cluster giving the same table as one process,
a killed sweep finishing only what is missing, a sweep extended with more values,
failed runs, and the collected table."""

from __future__ import annotations

import csv
import json
import shutil
import signal
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from cli_helpers import assert_one_line_error, kill_when, start_bedsim
from typer.testing import CliRunner

from bedsim.bed.store import read_bed
from bedsim.cli import app
from bedsim.config.io import spec_hash, validate_config
from bedsim.config.run_models import RunConfig
from bedsim.sweep.collect import SERIES_VARIABLES

pytestmark = pytest.mark.contract

runner = CliRunner()

TAU_STAR = (0.4, 0.2)  # both move grains on the small bed
RESTITUTION = (0.7, 0.5)
N_RUNS = len(TAU_STAR) * len(RESTITUTION)


def sweep_toml(bed_path: Path, out: Path | None = None, lists: str | None = None) -> str:
    """A sweep of 0.2 s runs over `bed_path`: tau_star x restitution (4 runs) unless `lists`."""
    if lists is None:
        lists = f"tau_star = {list(TAU_STAR)}\nrestitution = {list(RESTITUTION)}"
    text = (f'[base.bed]\npath = "{bed_path}"\n[base.run]\nduration = 0.2\noutput_interval = 0.05\n'
            f"[sweep]\n{lists}\n")
    return text + (f'out = "{out}"\n' if out is not None else "")


def invoke(*args: str):
    """`bedsim ARGS` in this process; stdout and stderr apart."""
    return runner.invoke(app, list(args))


def assert_ran(result) -> None:
    assert result.exit_code == 0, f"{result.stderr}\n{result.exception!r}"


def table(*folders: Path) -> xr.Dataset:
    """The collected table of run or sweep folders (read into memory)."""
    target = folders[0].parent / f".table-{time.monotonic_ns()}.nc"
    assert_ran(invoke("collect", *map(str, folders), "-o", str(target)))
    with xr.open_dataset(target) as ds:
        loaded = ds.load()
    target.unlink()
    return loaded


def assert_same_results(got: xr.Dataset, expected: xr.Dataset) -> None:
    """Every column equal exactly, the wall time aside."""
    for variable in SERIES_VARIABLES:
        if variable.name != "wall_time_s":
            np.testing.assert_array_equal(got[variable.name].values, expected[variable.name].values,
                                          err_msg=variable.name)


def summaries(folder: Path) -> dict[str, tuple[int, bytes]]:
    """Each finished run's summary.json in a sweep folder: (mtime in ns, bytes) by run id."""
    return {path.parent.name: (path.stat().st_mtime_ns, path.read_bytes())
            for path in folder.glob("*/summary.json")}


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh current folder, so that no run lands in the repository's runs/."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture(scope="module")
def reference(tmp_path_factory, small_bed) -> Path:
    """The sweep folder of the 4-run sweep run uninterrupted in this process."""
    root = tmp_path_factory.mktemp("reference")
    (root / "sweep.toml").write_text(sweep_toml(small_bed.path, root / "sweep"))
    result = invoke("sweep", str(root / "sweep.toml"))
    assert_ran(result)
    assert result.stdout == f"{root / 'sweep'}\n"
    return root / "sweep"


@pytest.fixture(scope="module")
def reference_table(reference: Path) -> xr.Dataset:
    return table(reference)


def test_a_dry_run_prints_one_json_line_per_run_and_writes_nothing(workdir: Path, small_bed) -> None:
    (workdir / "sweep.toml").write_text(sweep_toml(small_bed.path))
    result = invoke("sweep", "sweep.toml", "--dry-run")
    assert_ran(result)
    assert sorted(p.name for p in workdir.iterdir()) == ["sweep.toml"]
    lines = result.stdout.splitlines()
    assert len(lines) == N_RUNS
    records = [json.loads(line) for line in lines]
    assert [(r["tau_star"], r["restitution"]) for r in records] == [
        (t, rn) for t in TAU_STAR for rn in RESTITUTION]
    folders = {Path(r["out_dir"]).parent for r in records}
    assert len(folders) == 1 and folders.pop().parent == Path("runs")
    for record in records:
        assert set(record) == {"run_id", "out_dir", "tau_star", "restitution", "config"}
        config = validate_config(tomllib.loads(record["config"]), RunConfig)
        assert spec_hash(config) == record["run_id"] == Path(record["out_dir"]).name
        assert config.flow.tau_star == record["tau_star"]


def test_both_stresses_swept_is_refused_in_one_line(workdir: Path, small_bed) -> None:
    lists = "tau_star = [0.2, 0.4]\nshear_stress = [15.0]"
    (workdir / "bad.toml").write_text(sweep_toml(small_bed.path, lists=lists))
    for extra in ([], ["--dry-run"]):
        result = invoke("sweep", "bad.toml", *extra)
        assert result.exit_code == 2
        assert_one_line_error(result.stderr, "bad.toml: sweep.shear_stress = [15.0]",
                              "must not be given together with tau_star")
        assert result.stdout == ""
    assert sorted(p.name for p in workdir.iterdir()) == ["bad.toml"]


def test_a_sweep_writes_one_folder_per_run_and_a_rerun_reuses_them(reference: Path, small_bed) -> None:
    spec = reference.parent / "sweep.toml"
    dry = [json.loads(line) for line in invoke("sweep", str(spec), "--dry-run").stdout.splitlines()]
    ids = [record["run_id"] for record in dry]
    assert sorted(p.name for p in reference.iterdir()) == sorted([*ids, "sweep.toml"])
    for run_id in ids:
        assert {"config.toml", "run.nc", "summary.json"} <= {p.name for p in (reference / run_id).iterdir()}
        summary = json.loads((reference / run_id / "summary.json").read_text())
        assert summary["config_hash"] == run_id and summary["bed_hash"] == small_bed.bed_hash
    before = summaries(reference)

    again = invoke("sweep", str(spec), "--json")
    assert_ran(again)
    record = json.loads(again.stdout)
    assert record["out"] == str(reference)
    assert [r["run_id"] for r in record["runs"]] == ids
    assert {r["status"] for r in record["runs"]} == {"reused"}
    for run, expected in zip(record["runs"], dry, strict=True):
        assert (run["tau_star"], run["restitution"]) == (expected["tau_star"], expected["restitution"])
        summary = json.loads((reference / run["run_id"] / "summary.json").read_text())
        assert run["phi_mean"] == summary["phi_mean"] and run["phi_stderr"] == summary["phi_stderr"]
    assert "4 finished before" in again.stderr
    assert summaries(reference) == before


def test_two_local_workers_give_the_same_table(workdir: Path, small_bed, reference_table) -> None:
    (workdir / "sweep.toml").write_text(sweep_toml(small_bed.path, workdir / "two"))
    result = invoke("sweep", "sweep.toml", "--workers", "2", "--json")
    assert_ran(result)
    assert {r["status"] for r in json.loads(result.stdout)["runs"]} == {"done"}
    assert_same_results(table(workdir / "two"), reference_table)


def test_a_dask_cluster_gives_the_same_table(workdir: Path, small_bed, reference_table) -> None:
    distributed = pytest.importorskip("dask.distributed")
    (workdir / "sweep.toml").write_text(sweep_toml(small_bed.path, workdir / "dask"))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        result = invoke("sweep", "sweep.toml", "--scheduler", cluster.scheduler_address)
    assert_ran(result)
    assert result.stdout == f"{workdir / 'dask'}\n"
    assert_same_results(table(workdir / "dask"), reference_table)


def test_the_scheduler_option_without_dask_asks_for_the_extra(workdir: Path, small_bed, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    (workdir / "sweep.toml").write_text(sweep_toml(small_bed.path))
    result = invoke("sweep", "sweep.toml", "--scheduler", "tcp://127.0.0.1:1")
    assert result.exit_code == 2
    assert_one_line_error(result.stderr, "bedsim[dask]")
    assert sorted(p.name for p in workdir.iterdir()) == ["sweep.toml"]
    both = invoke("sweep", "sweep.toml", "--scheduler", "tcp://127.0.0.1:1", "--workers", "2")
    assert both.exit_code == 2
    assert_one_line_error(both.stderr, "--workers and --scheduler exclude each other")


def test_a_killed_sweep_run_again_finishes_only_the_missing_runs(workdir: Path, small_bed,
                                                                 reference_table) -> None:
    (workdir / "sweep.toml").write_text(sweep_toml(small_bed.path, workdir / "cut"))
    process = start_bedsim(["sweep", "sweep.toml"], workdir)
    kill_when(process, lambda: bool(summaries(workdir / "cut")), poll_s=0.01)
    assert process.returncode == -signal.SIGKILL, "the sweep ended before it could be killed"
    finished = summaries(workdir / "cut")
    assert 1 <= len(finished) < N_RUNS

    result = invoke("sweep", "sweep.toml", "--json")
    assert_ran(result)
    statuses = {r["run_id"]: r["status"] for r in json.loads(result.stdout)["runs"]}
    assert {k for k, status in statuses.items() if status == "reused"} == set(finished)
    assert {k for k, status in statuses.items() if status == "done"} == set(statuses) - set(finished)
    now = summaries(workdir / "cut")
    assert {k: now[k] for k in finished} == finished, "a finished run was touched"
    assert len(now) == N_RUNS
    assert_same_results(table(workdir / "cut"), reference_table)


def test_a_folder_holding_another_sweep_is_refused(workdir: Path, small_bed, reference: Path) -> None:
    before = summaries(reference)
    overlapping = f"tau_star = [{TAU_STAR[0]}, 0.3]\nrestitution = {list(RESTITUTION)}"
    for lists in ("tau_star = [0.3]", overlapping):
        (workdir / "other.toml").write_text(sweep_toml(small_bed.path, reference, lists=lists))
        for extra in ([], ["--dry-run"]):
            result = invoke("sweep", "other.toml", *extra)
            assert result.exit_code == 2
            assert_one_line_error(result.stderr, f"sweep folder {reference} holds another sweep",
                                  str(reference / "sweep.toml"))
            assert result.stdout == ""
    (workdir / "stuff").mkdir()
    (workdir / "stuff" / "notes.txt").write_text("mine\n")
    (workdir / "stuffed.toml").write_text(sweep_toml(small_bed.path, workdir / "stuff"))
    stuffed = invoke("sweep", "stuffed.toml")
    assert stuffed.exit_code == 2
    assert_one_line_error(stuffed.stderr, "is not empty and holds no sweep.toml")
    assert sorted(p.name for p in (workdir / "stuff").iterdir()) == ["notes.txt"]
    assert summaries(reference) == before


def test_a_sweep_with_more_values_extends_the_folder_and_a_part_of_it_finishes_only_its_runs(
        workdir: Path, small_bed, reference: Path) -> None:
    copy = workdir / "grown"
    shutil.copytree(reference, copy)
    before = summaries(copy)
    stored = (copy / "sweep.toml").read_text()
    grown = f"tau_star = {list(TAU_STAR)}\nrestitution = {[*RESTITUTION, 0.9]}"
    (workdir / "grown.toml").write_text(sweep_toml(small_bed.path, copy, lists=grown))
    result = invoke("sweep", "grown.toml", "--json")
    assert_ran(result)
    statuses = {r["run_id"]: r["status"] for r in json.loads(result.stdout)["runs"]}
    assert {k for k, status in statuses.items() if status == "reused"} == set(before)
    assert len([status for status in statuses.values() if status == "done"]) == len(TAU_STAR)
    now = summaries(copy)
    assert {k: now[k] for k in before} == before, "a finished run was touched"
    spec = tomllib.loads((copy / "sweep.toml").read_text())
    assert spec != tomllib.loads(stored) and spec["sweep"]["restitution"] == [*RESTITUTION, 0.9]

    part = "tau_star = [0.2]\nrestitution = [0.9]"
    (workdir / "part.toml").write_text(sweep_toml(small_bed.path, copy, lists=part))
    grown_spec = (copy / "sweep.toml").read_bytes()
    again = invoke("sweep", "part.toml", "--json")
    assert_ran(again)
    assert [r["status"] for r in json.loads(again.stdout)["runs"]] == ["reused"]
    assert (copy / "sweep.toml").read_bytes() == grown_spec, "a part of the sweep replaced its spec"
    assert summaries(copy) == now


def test_a_failed_run_is_reported_and_the_others_finish(workdir: Path, small_bed, reference: Path) -> None:
    copy = workdir / "copy"
    shutil.copytree(reference, copy)
    (workdir / "sweep.toml").write_text(sweep_toml(small_bed.path, copy))
    broken, redone, *kept = sorted(p.name for p in copy.iterdir() if p.is_dir())
    (copy / broken / "summary.json").unlink()
    (copy / broken / "config.toml").write_text((copy / kept[0] / "config.toml").read_text())
    for name in ("summary.json", "run.nc"):
        (copy / redone / name).unlink()

    result = invoke("sweep", "sweep.toml", "--json")
    assert result.exit_code == 2
    errors = [line for line in result.stderr.splitlines() if line.startswith("bedsim: error: ")]
    assert len(errors) == 1 and f"run {broken} (" in errors[0] and "another config" in errors[0]
    statuses = {r["run_id"]: r["status"] for r in json.loads(result.stdout)["runs"]}
    assert statuses == {broken: "failed", redone: "done", **{k: "reused" for k in kept}}
    failed = next(r for r in json.loads(result.stdout)["runs"] if r["status"] == "failed")
    assert failed["phi_mean"] is None and "another config" in failed["error"]
    assert (copy / redone / "summary.json").exists()
    assert "1 failed" in result.stderr


def test_collect_writes_a_sorted_table_with_units_and_a_csv(workdir: Path, reference: Path) -> None:
    result = invoke("collect", str(reference), "-o", "series.nc", "--csv", "series.csv")
    assert_ran(result)
    assert result.stdout == "series.nc\nseries.csv\n"
    with xr.open_dataset("series.nc") as ds:
        assert ds.sizes == {"run": N_RUNS}
        assert ds.attrs["Conventions"] == "CF-1.10" and "bedsim" in ds.attrs["source"]
        for variable in SERIES_VARIABLES:
            assert ds[variable.name].dims == ("run",)
            assert ds[variable.name].attrs["long_name"] == variable.long_name
            assert ds[variable.name].attrs.get("units") == variable.units, variable.name
        keys = list(zip(ds["tau_star"].values, ds["restitution"].values, strict=True))
        assert keys == sorted((t, rn) for t in TAU_STAR for rn in RESTITUTION)
        assert ds["seed"].dtype == np.int64 and np.all(ds["phi_mean"].values > 0.0)
        for k, run_id in enumerate(ds["run_id"].values):
            summary = json.loads((reference / str(run_id) / "summary.json").read_text())
            assert ds["phi_mean"].values[k] == summary["phi_mean"]
            assert ds["shear_stress"].values[k] == summary["shear_stress_pa"]
        with open("series.csv", newline="") as handle:
            rows = list(csv.reader(handle))
        assert rows[0] == [v.name for v in SERIES_VARIABLES]
        assert len(rows) == N_RUNS + 1
        assert [row[0] for row in rows[1:]] == [str(x) for x in ds["run_id"].values]
        phi_column = rows[0].index("phi_mean")
        assert [float(row[phi_column]) for row in rows[1:]] == list(ds["phi_mean"].values)
    # the run folders one by one, in any order, give the same table
    folders = sorted((p for p in reference.iterdir() if p.is_dir()), reverse=True)
    assert_same_results(table(*folders, reference), table(reference))

    again = invoke("collect", str(reference), "-o", "series.nc")
    assert again.exit_code == 2
    assert_one_line_error(again.stderr, "series.nc exists", "--overwrite")
    assert_ran(invoke("collect", str(reference), "-o", "series.nc", "--overwrite"))


def test_a_table_collected_before_joins_a_new_one_exactly(workdir: Path, reference: Path) -> None:
    """A run whose folder is gone lives on in its table: collect, report and plot read the
    CSV (and the netCDF) back bit for bit, and a table merged with run folders equals the
    table of all the folders."""
    from bedsim.sweep.collect import read_series

    folders = sorted(p for p in reference.iterdir() if p.is_dir())
    assert_ran(invoke("collect", *map(str, folders[:2]), "-o", "old.nc", "--csv", "old.csv"))
    for old in ("old.csv", "old.nc"):
        assert_same_results(read_series([Path(old)]), table(*folders[:2]))
        merged = invoke("collect", old, *map(str, folders), "-o", f"merged-{old}.nc")
        assert_ran(merged)
        assert merged.stderr.count("already collected from") == 2
        with xr.open_dataset(f"merged-{old}.nc") as ds:
            assert_same_results(ds.load(), table(reference))
            assert ds["phi_mean"].attrs["units"] == "1" and ds.sizes == {"run": N_RUNS}
    # a CSV that is not a table: one line naming the file and the row or the columns
    lines = Path("old.csv").read_text().splitlines()
    cells = lines[1].split(",")
    cells[lines[0].split(",").index("restitution")] = "half"
    Path("bad.csv").write_text("\n".join([lines[0], ",".join(cells), *lines[2:]]) + "\n")
    bad = invoke("collect", "bad.csv", "-o", "bad.nc")
    assert bad.exit_code == 2
    assert_one_line_error(bad.stderr, "bad.csv, row 2", "is not a number")
    Path("other.csv").write_text("a,b\n1,2\n")
    other = invoke("report", "other.csv")
    assert other.exit_code == 2
    assert_one_line_error(other.stderr, "other.csv is not a table written by bedsim collect", "missing: run_id")
    assert not Path("bad.nc").exists()


def test_collect_leaves_out_an_unfinished_run_unless_strict(workdir: Path, reference: Path) -> None:
    copy = workdir / "copy"
    shutil.copytree(reference, copy)
    unfinished = min(p for p in copy.iterdir() if p.is_dir())
    (unfinished / "summary.json").unlink()
    result = invoke("collect", str(copy), "-o", "series.nc")
    assert_ran(result)
    assert f"{unfinished}: unfinished run (no summary.json): left out" in result.stderr
    with xr.open_dataset("series.nc") as ds:
        assert ds.sizes["run"] == N_RUNS - 1 and unfinished.name not in ds["run_id"].values
    strict = invoke("collect", str(copy), "-o", "strict.nc", "--strict")
    assert strict.exit_code == 2
    assert_one_line_error(strict.stderr, str(unfinished), "unfinished")
    assert not (workdir / "strict.nc").exists()
    missing = invoke("collect", "nowhere", "-o", "x.nc")
    assert missing.exit_code == 2
    assert_one_line_error(missing.stderr, "nowhere does not exist")


def test_bed_seeds_settle_one_bed_each_and_collect_tells_them_apart(workdir: Path) -> None:
    (workdir / "beds.toml").write_text(
        "[base.bed]\ngrain_count = 200\nlength_x = 0.03\nlength_y = 0.03\n"
        "[base.bed.settling]\nbatch_size = 100\n"
        "[base.flow]\ntau_star = 0.3\n[base.run]\nduration = 0.2\noutput_interval = 0.05\n"
        '[sweep]\nbed_seed = [1, 2]\nout = "beds"\n')
    result = invoke("sweep", "beds.toml", "--workers", "2")
    assert_ran(result)
    assert len(list((workdir / "runs" / "beds").glob("*.nc"))) == 2, "one stored bed per seed"
    assert result.stderr.count("settling: 100%") == 2, "each bed's settling is reported"
    collected = table(workdir / "beds")
    assert list(collected["bed_seed"].values) == [1, 2]
    assert len(set(collected["bed_hash"].values)) == 2
    first, second = (read_bed(path)[0] for path in sorted((workdir / "runs" / "beds").glob("*.nc")))
    assert not np.array_equal(first.x, second.x), "replicates stand on different beds"


def test_the_temporary_of_a_killed_sweep_toml_write_does_not_make_the_folder_another_sweeps(
        workdir: Path, small_bed) -> None:
    folder = workdir / "killed"
    folder.mkdir()
    leftover = folder / ".sweep.toml.0123456789ab.tmp"
    leftover.write_text("[sweep]\n")
    (workdir / "killed.toml").write_text(sweep_toml(small_bed.path, folder))
    assert_ran(invoke("sweep", "killed.toml", "--dry-run"))
    assert leftover.exists(), "a dry run changed the folder"
    (folder / ".notes.txt.0123456789ab.tmp").write_text("mine\n")
    refused = invoke("sweep", "killed.toml", "--dry-run")
    assert refused.exit_code == 2
    assert_one_line_error(refused.stderr, "is not empty and holds no sweep.toml")
