"""The fault matrix, bad input: every case is a real `bedsim` process given a bad config,
command line, bed file, checkpoint or sweep file. Each must exit 2 with one line naming
the problem, print no traceback, and write or change nothing (docs/reliability.md).

The cases run four at a time in one module fixture; each test checks one of them.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import netCDF4
import numpy as np
import pytest

from bedsim.bed.store import bed_data_sha256, read_bed
from bedsim.run.checkpoint import CHECKSUM, _checksum
from cli_helpers import assert_one_line_error
from fault_helpers import (
    FLOW,
    TINY_BED,
    folder_state,
    killed,
    run_bedsim,
    start,
    wait_for_pause,
)

pytestmark = pytest.mark.contract

RUN = '[bed]\npath = "good.nc"\n' + FLOW + "[run]\nduration = 0.4\noutput_interval = 0.02\n"
"""A run over the good bed file of the case folder."""
SWEEP = ('[base.bed]\npath = "good.nc"\n[base.flow]\ntau_star = 0.25\n'
         "[base.run]\nduration = 0.2\noutput_interval = 0.02\n")
"""The base of a sweep over the good bed file; each case adds its [sweep]."""

Edit = Callable[[Path], None]


@dataclass(frozen=True)
class Case:
    """One bad input: the files to write into a copy of the assets (text, bytes, or a
    function of the case folder), the command, and what the error line must name."""

    name: str
    args: list[str]
    names: tuple[str, ...]
    files: dict[str, str | bytes | Edit] = field(default_factory=dict)


def _bed_edit(change: Callable[[dict[str, np.ndarray]], None], rehash: bool = True) -> Edit:
    """Write bad.nc: good.nc with its arrays changed by ``change`` (and, with ``rehash``,
    its data_sha256 made to match, so that the check under test is the one that fires)."""

    def edit(folder: Path) -> None:
        shutil.copy(folder / "good.nc", folder / "bad.nc")
        bed, _ = read_bed(folder / "good.nc")
        arrays = {name: np.array(getattr(bed, name)) for name in ("x", "y", "z", "diameter")}
        change(arrays)
        with netCDF4.Dataset(folder / "bad.nc", "a") as dataset:
            for name, values in arrays.items():
                dataset.variables[name][:] = values
            if rehash:
                changed = bed._replace(**arrays) if hasattr(bed, "_replace") else type(bed)(
                    **{**bed.__dict__, **arrays})
                dataset.setncattr("data_sha256", bed_data_sha256(changed))

    return edit


def _nc_edit(change: Callable[[netCDF4.Dataset], None]) -> Edit:
    """Write bad.nc: good.nc changed in place by ``change(dataset)``."""

    def edit(folder: Path) -> None:
        shutil.copy(folder / "good.nc", folder / "bad.nc")
        with netCDF4.Dataset(folder / "bad.nc", "a") as dataset:
            change(dataset)

    return edit


def _truncate(path: str) -> Edit:
    """Cut the file at ``path`` (in the case folder) to half its bytes."""

    def edit(folder: Path) -> None:
        data = (folder / path).read_bytes()
        (folder / path).write_bytes(data[: len(data) // 2])

    return edit


def _checkpoint_edit(change: Callable[[dict[str, np.ndarray]], None], rehash: bool,
                     name: str = "cut/checkpoint.npz") -> Edit:
    """Rewrite the checkpoint ``name`` (default cut/checkpoint.npz) with its entries
    changed by ``change`` (and, with ``rehash``, its checksum made to match)."""

    def edit(folder: Path) -> None:
        path = folder / name
        with np.load(path) as data:
            entries = {name: data[name] for name in data.files}
        change(entries)
        if rehash:
            entries[CHECKSUM] = np.asarray(_checksum(entries))
        with open(path, "wb") as handle:
            np.savez(handle, **entries)

    return edit


def _shift_first_grain(entries: dict[str, np.ndarray]) -> None:
    entries["grains.pos"] = entries["grains.pos"].copy()
    entries["grains.pos"][0, 0] += 1e-9


def _overlap_two_grains(arrays: dict[str, np.ndarray]) -> None:
    top = int(np.argmax(arrays["z"]))
    below = int(np.argsort(arrays["z"])[-2])
    for name in ("x", "y"):
        arrays[name][top] = arrays[name][below]
    arrays["z"][top] = arrays["z"][below] + 0.1 * arrays["diameter"][below]


def _sink_top_grain(arrays: dict[str, np.ndarray]) -> None:
    top = int(np.argmax(arrays["z"]))
    arrays["z"][top] = -arrays["diameter"][top]


def _nan_top_grain(arrays: dict[str, np.ndarray]) -> None:
    arrays["z"][int(np.argmax(arrays["z"]))] = np.nan


def _bad_bed_run(bed: str = "bad.nc", extra: str = "") -> str:
    return RUN.replace('"good.nc"', f'"{bed}"' + extra)


RESUME = ["run", "run.toml", "--out", "cut", "--resume"]
CHECKPOINT = "checkpoint cut/checkpoint.npz"
SETTLE_CHECKPOINT_FILE = ".half.nc.settle.npz"
"""The settle checkpoint of half.nc, a settle of bed.toml stopped part-way."""
SETTLE_RESUME = ["settle", "bed.toml", "--out", "half.nc", "--resume"]
SETTLE_CHECKPOINT = f"checkpoint {SETTLE_CHECKPOINT_FILE}"
SETTLE_REMEDY = "remove it, or settle without --resume, to settle from the start"

CASES = [
    # configs: settle
    Case("config-type", ["settle", "c.toml"], ("c.toml: bed.grain_count = \"many\"",),
         {"c.toml": '[bed]\ngrain_count = "many"\n'}),
    Case("config-range", ["settle", "c.toml"], ("c.toml: bed.grains.d50 = -0.004", "(m)"),
         {"c.toml": "[bed.grains]\nd50 = -0.004\n"}),
    Case("config-unit-in-value", ["settle", "c.toml"], ("c.toml: bed.grains.d50 = \"4 mm\"",),
         {"c.toml": '[bed.grains]\nd50 = "4 mm"\n'}),
    Case("config-unknown-key", ["settle", "c.toml"], ("c.toml: bed.grainz: unknown key",),
         {"c.toml": "[bed]\ngrainz = 4\n"}),
    Case("config-unknown-table", ["settle", "c.toml"], ("c.toml: bedd: unknown key",),
         {"c.toml": "[bedd]\nseed = 4\n"}),
    Case("config-conflicting-keys", ["settle", "c.toml"], ("c.toml: bed.depth", "grain_count"),
         {"c.toml": "[bed]\ngrain_count = 100\ndepth = 0.05\n"}),
    Case("config-binary", ["settle", "c.toml"], ("c.toml: invalid TOML: not UTF-8",),
         {"c.toml": bytes(np.random.default_rng(18).integers(0, 256, 600, dtype=np.uint8))}),
    Case("config-empty", ["settle", "c.toml"], ("c.toml: sets nothing", "configs/paper_bed.toml"),
         {"c.toml": ""}),
    Case("run-config-comments-only", ["run", "c.toml", "--out", "out"], ("c.toml: sets nothing",),
         {"c.toml": "# a run, one day\n\n"}),
    Case("config-huge-file", ["settle", "c.toml"], ("c.toml: is larger than 1048576 bytes",),
         {"c.toml": "# padding\n" * 120_000}),
    Case("config-huge-number", ["settle", "c.toml"], ("c.toml: bed.grain_count = 100000000000000000000",),
         {"c.toml": "[bed]\ngrain_count = 100000000000000000000\n"}),
    Case("config-deeply-nested", ["settle", "c.toml"], ("c.toml: invalid TOML: arrays or tables nested too deeply",),
         {"c.toml": "a = " + "[" * 50_000 + "]" * 50_000 + "\n"}),
    Case("config-box-too-small", ["settle", "c.toml"], ("c.toml: bed.length_x = 0.01", "d_max"),
         {"c.toml": "[bed]\nlength_x = 0.01\n"}),
    Case("config-missing", ["settle", "nope.toml"], ("nope.toml: no such file",)),
    # configs: run
    Case("run-nan-stress", ["run", "c.toml"], ("c.toml: flow.shear_stress = nan",),
         {"c.toml": RUN.replace("15.0", "nan")}),
    Case("run-inf-shields", ["run", "c.toml"], ("c.toml: flow.tau_star = inf",),
         {"c.toml": RUN.replace("shear_stress = 15.0", "tau_star = inf")}),
    Case("run-both-stresses", ["run", "c.toml"], ("c.toml: flow",),
         {"c.toml": RUN.replace("shear_stress = 15.0", "shear_stress = 15.0\ntau_star = 0.2")}),
    Case("run-interval-not-a-multiple", ["run", "c.toml"], ("c.toml: run.output_interval",),
         {"c.toml": RUN.replace("output_interval = 0.02", "output_interval = 0.0213")}),
    Case("run-negative-duration", ["run", "c.toml"], ("c.toml: run.duration = -1.0",),
         {"c.toml": RUN.replace("duration = 0.4", "duration = -1.0")}),
    Case("run-bed-path-and-spec", ["run", "c.toml"], ("c.toml: bed",),
         {"c.toml": RUN.replace('path = "good.nc"\n', 'path = "good.nc"\ngrain_count = 100\n')}),
    # command-line arguments
    Case("args-missing-config", ["run"], ("bedsim run: Missing argument",)),
    Case("args-negative-checkpoint", ["run", "run.toml", "--checkpoint-every", "-1"],
         ("bedsim run: Invalid value for '--checkpoint-every'",)),
    Case("args-zero-workers", ["sweep", "s.toml", "--workers", "0"], ("bedsim sweep: Invalid value for '--workers'",)),
    Case("args-overwrite-and-resume", ["run", "run.toml", "--overwrite", "--resume"],
         ("--overwrite and --resume exclude each other",)),
    Case("args-out-is-a-file", ["run", "run.toml", "--out", "afile"], ("afile is a file",),
         {"afile": "precious\n"}),
    Case("args-settle-out-is-a-folder", ["settle", "bed.toml", "--out", "adir"], ("adir is a directory",),
         {"adir/x": "precious\n"}),
    Case("args-settle-out-in-missing-folder", ["settle", "bed.toml", "--out", "no/such/bed.nc"],
         ("no/such/bed.nc: folder no/such does not exist",)),
    Case("args-workers-and-scheduler", ["sweep", "s.toml", "--workers", "2", "--scheduler", "tcp://127.0.0.1:9"],
         ("--workers and --scheduler exclude each other",), {"s.toml": SWEEP + "[sweep]\ntau_star = [0.3]\n"}),
    Case("args-unknown-option", ["run", "run.toml", "--frobnicate"], ("bedsim run: No such option: --frobnicate",)),
    # bed files
    Case("bed-truncated", ["run", "c.toml"], ("bed file bad.nc is not a readable netCDF bed file",),
         {"c.toml": _bad_bed_run(), "bad.nc": lambda folder: (shutil.copy(folder / "good.nc", folder / "bad.nc"),
                                                                _truncate("bad.nc")(folder))[-1]}),
    Case("bed-missing-variable", ["run", "c.toml"], ("bed file bad.nc lacks variable 'z'",),
         {"c.toml": _bad_bed_run(), "bad.nc": _nc_edit(lambda d: d.renameVariable("z", "height"))}),
    Case("bed-nan-position", ["run", "c.toml"], ("bed file bad.nc has non-finite values in z",),
         {"c.toml": _bad_bed_run(), "bad.nc": _bed_edit(_nan_top_grain)}),
    Case("bed-overlapping-grains", ["run", "c.toml"], ("bed file bad.nc has grains overlapping by",),
         {"c.toml": _bad_bed_run(), "bad.nc": _bed_edit(_overlap_two_grains)}),
    Case("bed-grain-below-plane", ["run", "c.toml"], ("bed file bad.nc has a grain whose centre lies more than "
                                                      "one radius below the plane",),
         {"c.toml": _bad_bed_run(), "bad.nc": _bed_edit(_sink_top_grain)}),
    Case("bed-altered-arrays", ["run", "c.toml"], ("bed file bad.nc has been altered or damaged",),
         {"c.toml": _bad_bed_run(), "bad.nc": _bed_edit(_sink_top_grain, rehash=False)}),
    Case("bed-wrong-hash", ["run", "c.toml"], ("bed file bad.nc has bed_hash 0123456789abcdef but its bed_spec "
                                               "hashes to",),
         {"c.toml": _bad_bed_run(), "bad.nc": _nc_edit(lambda d: d.setncattr("bed_hash", "0123456789abcdef"))}),
    Case("bed-other-spec-than-asked", ["run", "c.toml"], ("bed file good.nc was built from bed spec",
                                                          "the config asks for 0123456789abcdef"),
         {"c.toml": _bad_bed_run("good.nc", '\nbed_hash = "0123456789abcdef"')}),
    Case("bed-not-netcdf", ["run", "c.toml"], ("bed file bad.nc is not a readable netCDF bed file",),
         {"c.toml": _bad_bed_run(), "bad.nc": "x,y,z\n0,0,0\n"}),
    # checkpoints (cut/ holds a run of run.toml stopped with a checkpoint after 2 intervals)
    Case("checkpoint-truncated", RESUME, (CHECKPOINT, "is not readable (truncated or damaged?)"),
         {"cut/checkpoint.npz": _truncate("cut/checkpoint.npz")}),
    Case("checkpoint-altered", RESUME, (CHECKPOINT, "is damaged or was edited"),
         {"cut/checkpoint.npz": _checkpoint_edit(_shift_first_grain, rehash=False)}),
    Case("checkpoint-of-another-config", RESUME, (CHECKPOINT, "was written with config_hash"),
         {"cut/checkpoint.npz": lambda folder: shutil.copy(folder / "other" / "checkpoint.npz",
                                                           folder / "cut" / "checkpoint.npz")}),
    Case("checkpoint-of-another-engine", RESUME, (CHECKPOINT, "was written with engine_source 000000000000"),
         {"cut/checkpoint.npz": _checkpoint_edit(
             lambda e: e.update({"meta.engine_source": np.asarray("000000000000")}), rehash=True)}),
    Case("checkpoint-of-another-version", RESUME, (CHECKPOINT, "was written with bedsim_version 0.0.1"),
         {"cut/checkpoint.npz": _checkpoint_edit(
             lambda e: e.update({"meta.bedsim_version": np.asarray("0.0.1")}), rehash=True)}),
    Case("checkpoint-of-another-shape", RESUME, (CHECKPOINT, "was written by another run (pos differs)"),
         {"cut/checkpoint.npz": _checkpoint_edit(
             lambda e: e.update({"grains.pos": e["grains.pos"][:-1]}), rehash=True)}),
    # settle checkpoints (.half.nc.settle.npz: a settle of bed.toml into half.nc stopped part-way)
    Case("checkpoint-settle-truncated", SETTLE_RESUME,
         (SETTLE_CHECKPOINT, "is not readable (truncated or damaged?)", SETTLE_REMEDY),
         {SETTLE_CHECKPOINT_FILE: _truncate(SETTLE_CHECKPOINT_FILE)}),
    Case("checkpoint-settle-altered", SETTLE_RESUME, (SETTLE_CHECKPOINT, "is damaged or was edited", SETTLE_REMEDY),
         {SETTLE_CHECKPOINT_FILE: _checkpoint_edit(_shift_first_grain, rehash=False, name=SETTLE_CHECKPOINT_FILE)}),
    Case("checkpoint-settle-of-another-bed", SETTLE_RESUME,
         (SETTLE_CHECKPOINT, "was written with bed_hash 0123456789abcdef, this settle has"),
         {SETTLE_CHECKPOINT_FILE: _checkpoint_edit(lambda e: e.update({"meta.bed_hash": np.asarray("0123456789abcdef")}),
                                                   rehash=True, name=SETTLE_CHECKPOINT_FILE)}),
    Case("checkpoint-settle-of-another-engine", SETTLE_RESUME,
         (SETTLE_CHECKPOINT, "was written with engine_source 000000000000"),
         {SETTLE_CHECKPOINT_FILE: _checkpoint_edit(
             lambda e: e.update({"meta.engine_source": np.asarray("000000000000")}), rehash=True,
             name=SETTLE_CHECKPOINT_FILE)}),
    Case("checkpoint-settle-of-a-run", SETTLE_RESUME, (SETTLE_CHECKPOINT, "was written with bed_hash none"),
         {SETTLE_CHECKPOINT_FILE: lambda folder: shutil.copy(folder / "cut" / "checkpoint.npz",
                                                             folder / SETTLE_CHECKPOINT_FILE)}),
    Case("checkpoint-settle-bad-loop-state", SETTLE_RESUME,
         (SETTLE_CHECKPOINT, "holds a settle state that cannot be taken up (released = -1 of 200 grains)"),
         {SETTLE_CHECKPOINT_FILE: _checkpoint_edit(lambda e: e.update({"loop.released": np.asarray(-1)}),
                                                   rehash=True, name=SETTLE_CHECKPOINT_FILE)}),
    # sweep files
    Case("sweep-empty-list", ["sweep", "s.toml"], ("s.toml: sweep.tau_star = []",),
         {"s.toml": SWEEP + "[sweep]\ntau_star = []\n"}),
    Case("sweep-not-a-list", ["sweep", "s.toml"], ("s.toml: sweep.tau_star = 0.3",),
         {"s.toml": SWEEP + "[sweep]\ntau_star = 0.3\n"}),
    Case("sweep-unknown-key", ["sweep", "s.toml"], ("s.toml: sweep.taustar: unknown key",),
         {"s.toml": SWEEP + "[sweep]\ntaustar = [0.3]\n"}),
    Case("sweep-both-stresses", ["sweep", "s.toml"], ("s.toml: sweep.shear_stress = [15.0]",),
         {"s.toml": SWEEP + "[sweep]\ntau_star = [0.3]\nshear_stress = [15.0]\n"}),
    Case("sweep-negative-value", ["sweep", "s.toml"], ("s.toml: sweep.tau_star",),
         {"s.toml": SWEEP + "[sweep]\ntau_star = [-0.1]\n"}),
    Case("sweep-bed-seed-over-a-bed-file", ["sweep", "s.toml"], ("s.toml: sweep.bed_seed",),
         {"s.toml": SWEEP + "[sweep]\ntau_star = [0.3]\nbed_seed = [1, 2]\n"}),
    Case("sweep-out-is-a-file", ["sweep", "s.toml"], ("sweep folder afile is a file",),
         {"s.toml": SWEEP + '[sweep]\ntau_star = [0.3]\nout = "afile"\n', "afile": "precious\n"}),
    Case("sweep-bad-base", ["sweep", "s.toml"], ("s.toml: base.flow.tau_star = \"x\"",),
         {"s.toml": SWEEP.replace("tau_star = 0.25", 'tau_star = "x"') + "[sweep]\ntau_star = [0.3]\n"}),
]


@dataclass(frozen=True)
class Outcome:
    """What one case did: exit status, stdout, stderr, and its folder before and after."""

    returncode: int
    stdout: str
    stderr: str
    before: dict
    after: dict


def _checkpointed_run(root: Path, config: str, folder: str) -> None:
    """A run of ``config`` into root/folder stopped by SIGKILL at its third interval,
    checkpointed after its second."""
    process = start(["run", config, "--out", folder, "--checkpoint-every", "0"], root, pause="interval:3")
    wait_for_pause(process, root)
    killed(process)
    (root / "pause.mark").unlink()
    assert (root / folder / "checkpoint.npz").is_file()


def _checkpointed_settle(root: Path) -> None:
    """A settle of bed.toml into root/half.nc stopped by SIGKILL after its tenth
    compiled call, checkpointed after each."""
    process = start(["settle", "bed.toml", "--out", "half.nc", "--checkpoint-every", "0"], root,
                    pause="settle-call:11")
    wait_for_pause(process, root)
    killed(process)
    (root / "pause.mark").unlink()
    assert (root / SETTLE_CHECKPOINT_FILE).is_file() and not (root / "half.nc").exists()


@pytest.fixture(scope="module")
def assets(tmp_path_factory) -> Path:
    """A good bed file, a run config over it, a run of it stopped at a checkpoint (cut/),
    one of another config (other/) and a settle stopped at a checkpoint (half.nc's)."""
    root = tmp_path_factory.mktemp("assets")
    (root / "bed.toml").write_text(TINY_BED)
    settled = run_bedsim(["settle", "bed.toml", "--out", "good.nc"], root)
    assert settled.returncode == 0, settled.stderr
    (root / "run.toml").write_text(RUN)
    (root / "other.toml").write_text(RUN.replace("15.0", "16.0"))
    _checkpointed_run(root, "run.toml", "cut")
    _checkpointed_run(root, "other.toml", "other")
    _checkpointed_settle(root)
    return root


def _prepare_case(case: Case, assets: Path, base: Path) -> Path:
    """The case's folder: the assets with its files written or edited in."""
    folder = base / case.name
    shutil.copytree(assets, folder)
    for name, content in case.files.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if callable(content):
            content(folder)
        elif isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
    return folder


def _run_case(case: Case, folder: Path) -> Outcome:
    before = folder_state(folder)
    result = run_bedsim(case.args, folder, timeout=300)
    return Outcome(result.returncode, result.stdout, result.stderr, before, folder_state(folder))


@pytest.fixture(scope="module")
def outcomes(assets: Path, tmp_path_factory) -> dict[str, Outcome]:
    """Every case, its folder prepared in this thread (the netCDF library is not
    thread-safe: edits from several threads at once fail with an HDF error), then run
    four at a time."""
    base = tmp_path_factory.mktemp("cases")
    folders = {case.name: _prepare_case(case, assets, base) for case in CASES}
    with ThreadPoolExecutor(max_workers=4) as pool:
        futures = {case.name: pool.submit(_run_case, case, folders[case.name]) for case in CASES}
    return {name: future.result() for name, future in futures.items()}


def test_the_matrix_holds_at_least_forty_cases_across_every_kind_of_input() -> None:
    kinds = {case.name.split("-")[0] for case in CASES}
    assert kinds == {"config", "run", "args", "bed", "checkpoint", "sweep"}
    assert len(CASES) >= 40 and len({case.name for case in CASES}) == len(CASES)


@pytest.mark.parametrize("case", CASES, ids=[case.name for case in CASES])
def test_bad_input_exits_2_with_one_line_and_changes_nothing(case: Case, outcomes: dict[str, Outcome]) -> None:
    outcome = outcomes[case.name]
    assert outcome.returncode == 2, (outcome.returncode, outcome.stderr)
    assert_one_line_error(outcome.stderr, *case.names)
    assert outcome.stdout == ""
    assert outcome.after == outcome.before, "a refused input must write or change nothing"
