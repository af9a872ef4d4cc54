"""Running the runs of a sweep: in this process, in local worker processes, or on a
dask.distributed cluster.

Each run goes to <sweep folder>/<run id>/ through ``run_scene(..., resume=True)``: a run
whose folder holds a summary.json is finished and is not started again, an unfinished
one continues from its last checkpoint (or starts again if it had none). So a killed
sweep, run again, finishes only what is missing. The sweep folder holds sweep.toml, the
normalised sweep spec, and refuses a sweep of another spec; a sweep that adds values to
its lists extends it (the finished runs are reused), one that holds only some of its
runs finishes those.

Before any worker starts, the shared bed (one per bed seed) is loaded (settled and
stored first if it is missing) and, when runs go to other processes, every kernel a
run calls is compiled or loaded from the numba cache here, once per compiled scene, so
that the workers load compiled code from the cache instead of each compiling it at the
same time; they then get the longest runs first.

On a dask cluster every worker must import bedsim and see the sweep folder, the runs/
folder and the bed file at the same paths as this process (a shared file system);
relative paths are resolved here. A worker process runs one run at a time, so start
workers with one thread each (``dask worker ADDRESS --nthreads 1 --nworkers N``).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import sys
import signal
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bedsim import interrupt
from bedsim.atomic import is_leftover, remove_leftovers, write_text_atomic
from bedsim.bed.arrays import BedArrays
from bedsim.config.io import load_config, normalised_toml
from bedsim.config.models import BedSpec
from bedsim.config.run_models import BedFileRef, RunConfig
from bedsim.config.sweep_models import SweepConfig
from bedsim.engine.features import Features
from bedsim.errors import BedsimError
from bedsim.interrupt import Interrupted
from bedsim.locks import folder_lock, is_lock_file
from bedsim.progress import format_seconds
from bedsim.run.bedsource import StoredBed, obtain_bed
from bedsim.run.folder import run_scene
from bedsim.run.scene import build_scene, scene_features
from bedsim.run.simulation import Simulation
from bedsim.sweep.expand import SweptRun, expand, swept_text

__all__ = ["RunOutcome", "run_sweep", "check_sweep_folder", "compile_scene", "warm_kernels", "warm_every_scene",
           "longest_first", "SWEEP_FILE", "DASK_MISSING"]

SWEEP_FILE = "sweep.toml"
"""The normalised sweep spec, in the sweep folder."""

SUMMARY_FILE = "summary.json"
"""What a finished run leaves in its folder."""

STOP_POLL_S = 0.25
"""Seconds between a dask-run's looks at its sweep's stop event (``_stopped_by``)."""
PARENT_POLL_S = 1.0
"""How often a local worker checks that the sweep that started it still runs (s)."""

ONE_RUN_AT_A_TIME = threading.Lock()
"""Held by each run in a process: netCDF4 is not thread-safe, so a dask worker with
several threads runs its runs one after the other (give workers one thread each)."""

DASK_MISSING = "--scheduler needs dask.distributed: install bedsim[dask] (pip install 'bedsim[dask]')"

Say = Callable[[str], None]


@dataclass(frozen=True)
class RunOutcome:
    """What became of one run: status "done" (run now), "reused" (finished before) or
    "failed"; its summary (None when failed) and the error message (None unless failed)."""

    run: SweptRun
    status: str
    summary: dict[str, Any] | None = None
    error: str | None = None


def _stored_sweep(folder: Path) -> SweepConfig | None:
    """The sweep spec stored in ``folder`` (None when it holds none)."""
    stored = folder / SWEEP_FILE
    if not stored.exists():
        return None
    try:
        return load_config(stored, SweepConfig)
    except BedsimError as error:
        raise BedsimError(f"sweep folder {folder} holds an unreadable {SWEEP_FILE} ({error})") from None


def check_sweep_folder(sweep: SweepConfig, folder: Path, runs: Sequence[SweptRun] | None = None) -> bool:
    """Refuse a sweep folder that is a file, that holds another sweep, or that holds
    other files and no sweep.toml (a lock, or the temporary of a killed sweep.toml write,
    does not count); return whether ``sweep``'s spec is to be stored
    there (no sweep.toml yet, or ``sweep`` extends the stored one).

    The sweep stored there (its sweep.toml) is another one unless one of the two holds
    every run of the other: a sweep that adds values to the stored one's lists extends
    it, and one whose runs are all among the stored one's finishes only those.
    runs: ``sweep``'s runs when already expanded.
    """
    if folder.exists() and not folder.is_dir():
        raise BedsimError(f"sweep folder {folder} is a file: give another [sweep] out")
    other = _stored_sweep(folder)
    if other is None:
        if folder.is_dir() and any(not (is_lock_file(entry) or is_leftover(entry, SWEEP_FILE))
                                   for entry in folder.iterdir()):
            raise BedsimError(f"{folder} is not empty and holds no {SWEEP_FILE}: give another [sweep] out")
        return True
    if normalised_toml(other.identity()) == normalised_toml(sweep.identity()):
        return False
    ours = {run.run_id for run in (expand(sweep) if runs is None else runs)}
    theirs = {run.run_id for run in expand(other)}
    if not (ours >= theirs or ours <= theirs):
        raise BedsimError(f"sweep folder {folder} holds another sweep (see {folder / SWEEP_FILE}): "
                          f"give another [sweep] out, or a sweep that holds every run of that one")
    return ours > theirs


@contextmanager
def _claimed_sweep_folder(sweep: SweepConfig, folder: Path, runs: Sequence[SweptRun]) -> Iterator[None]:
    """Create the sweep folder, lock it while inside (a second sweep writing there is
    refused, ``bedsim.locks.FolderBusyError``), check it again under the lock and
    write ``sweep``'s spec to its sweep.toml when it is to be stored there."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BedsimError(f"cannot write sweep folder {folder}: {error.strerror or error}") from None
    with folder_lock(folder, "sweep folder"):
        store = check_sweep_folder(sweep, folder, runs)
        try:
            remove_leftovers(folder / SWEEP_FILE)  # of a sweep killed while writing it
            if store:
                write_text_atomic(folder / SWEEP_FILE, normalised_toml(sweep), rename_pause="sweep-spec-rename")
        except OSError as error:
            raise BedsimError(f"cannot write sweep folder {folder}: {error.strerror or error}") from None
        yield


def compile_scene(config: RunConfig, arrays: BedArrays, spec: BedSpec, features: Features | None = None) -> None:
    """Compile, or load from the numba cache, every kernel a run of ``config`` calls
    (its step with ``features``, default the config's), by building its scene over the
    bed ``arrays`` settled from ``spec`` and advancing it one step. A run that records
    trajectories calls the same compiled loop (``Scene.advance_tracking``)."""
    Simulation.stretch(build_scene(config, arrays, spec, features=features), 1).run()


def warm_kernels(config: RunConfig, bed: StoredBed) -> None:
    """``compile_scene`` for a run of ``config`` over the stored ``bed``."""
    compile_scene(config, bed.arrays, bed.spec)


def warm_every_scene(pending: Sequence[SweptRun], bed: StoredBed, warm=warm_kernels) -> int:
    """``warm`` (default ``warm_kernels``) over ``bed`` once for each distinct compiled
    step among the ``pending`` runs (``run.scene.scene_features``: shelter length 0 or
    a saltation scene has its own), so that parallel workers only load them from the
    cache and never compile into it at once. Returns how many were warmed."""
    seen = set()
    for run in pending:
        features = scene_features(run.config)
        if features not in seen:
            seen.add(features)
            warm(run.config, bed)
    return len(seen)


def _say_to_stderr(message: str) -> None:
    """A worker's messages: its stderr, one write a line (so that workers' lines do not mix)."""
    sys.stderr.write(message + "\n")
    sys.stderr.flush()


def _run_one(config: RunConfig, out_dir: str, runs_dir: str, cwd: str,
             say: Say = _say_to_stderr, stop_event: str | None = None) -> tuple[str, Any]:
    """Run (or resume, or read back) one run of a sweep; in a worker or in this process.

    Returns ("done", summary), ("failed", one-line message): a BedsimError is passed
    back as its message, since not every error class survives pickling; or
    ("interrupted", what was kept) after a SIGINT or SIGTERM (the run then stopped at
    the step under way with a checkpoint, or was not started). stop_event: on a dask
    worker, the name of the sweep's stop event (``_stopped_by``).
    """
    if stop_event is not None:
        with _stopped_by(stop_event):
            return _run_one(config, out_dir, runs_dir, cwd, say)
    if interrupt.requested() is not None:
        return "interrupted", "not started"
    try:
        if (isinstance(config.bed, BedFileRef) and not config.bed.path.is_absolute()
                and Path.cwd().resolve() != Path(cwd)):
            raise BedsimError(f"bed.path = {str(config.bed.path)!r} is relative and this worker "
                              f"runs in {Path.cwd()}, not {cwd}: give an absolute bed path")
        with ONE_RUN_AT_A_TIME:
            return "done", run_scene(config, out_dir, resume=True, runs_dir=runs_dir, say=say)
    except BedsimError as error:
        return "failed", str(error)
    except Interrupted as stop:
        return "interrupted", stop.where


@contextmanager
def _stopped_by(name: str) -> Iterator[None]:
    """On a dask worker, inside: the sweep's stop event ``name`` (a dask.distributed
    Event, set when the sweep is interrupted) stops the run as a SIGTERM would, at the
    step under way with a checkpoint; set already, the run does not start. No signal
    reaches a run on a cluster. A stop left from an earlier sweep is forgotten."""
    from dask.distributed import Event

    event = Event(name)
    if event.is_set():
        interrupt.request(signal.SIGTERM)
        yield
        return
    interrupt.forget()
    done = threading.Event()

    def watch() -> None:
        while not done.is_set():
            if event.wait(timeout=STOP_POLL_S):
                interrupt.request(signal.SIGTERM)
                return

    watcher = threading.Thread(target=watch, name="bedsim-stop-watch", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        done.set()
        watcher.join()


def _watch_parent(parent: int) -> None:
    """Initializer of a local worker: exit when the sweep that started it (pid ``parent``)
    is gone (killed), rather than run on unseen; its unfinished run resumes when the
    sweep runs again. The sweep's pid is passed in, not read here: a worker that starts
    after its sweep was killed already has another parent, and exits at once.
    SIGTERM (which the sweep passes on when it is interrupted) stops the worker's run at
    its next output interval with a checkpoint; SIGINT is left to the sweep."""
    interrupt.install_handlers(worker=True)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="bedsim-parent-watch", daemon=True).start()


Results = Iterator[tuple[SweptRun, tuple[str, Any]]]


def _in_this_process(pending: Sequence[SweptRun], runs_dir: Path, cwd: str, say: Say) -> Results:
    """The runs one after the other in this process."""
    for run in pending:
        yield run, _run_one(run.config, str(run.out_dir.resolve()), str(runs_dir), cwd, say)


def _in_local_processes(pending: Sequence[SweptRun], workers: int, runs_dir: Path, cwd: str) -> Results:
    """The runs in up to ``workers`` spawned local processes, as they finish."""
    pool = ProcessPoolExecutor(max_workers=min(workers, len(pending)),
                               mp_context=multiprocessing.get_context("spawn"),
                               initializer=_watch_parent, initargs=(os.getpid(),))
    def pass_on(signum: int) -> None:
        """The sweep was interrupted: ask every worker to stop at a clean point."""
        for process in list(getattr(pool, "_processes", {}).values()):
            try:
                os.kill(process.pid, signal.SIGTERM)
            except (ProcessLookupError, AttributeError):
                pass

    try:
        with interrupt.on_interrupt(pass_on):
            futures = {pool.submit(_run_one, run.config, str(run.out_dir.resolve()), str(runs_dir), cwd): run
                       for run in pending}
            for future in as_completed(futures):
                try:
                    result = future.result()
                except BrokenProcessPool:
                    if interrupt.requested() is None:
                        raise
                    # the interrupt reached a worker still starting, before its handler was
                    # in place, and ended it: the pool then stops the others with SIGTERM,
                    # which each takes as a stop at a checkpoint (runs are kill-safe in any case)
                    result = ("interrupted", "not started")
                yield futures[future], result
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask_client(address: str):
    """A dask.distributed Client of the scheduler at ``address``; one-line errors when dask
    is not installed or the scheduler cannot be reached."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise BedsimError(DASK_MISSING) from None
    try:
        return Client(address)
    except (OSError, TimeoutError, ValueError, TypeError) as error:
        raise BedsimError(f"--scheduler {address}: cannot reach a dask scheduler there "
                          f"({type(error).__name__}: {error})") from None


def _on_dask(pending: Sequence[SweptRun], client, runs_dir: Path, cwd: str) -> Results:
    """The runs submitted through dask.distributed ``client``, as they finish."""
    from dask.distributed import Event
    from dask.distributed import as_completed as dask_completed

    token = uuid.uuid4().hex[:8]
    stop = Event(f"bedsim-stop-{token}", client=client)
    futures = {client.submit(_run_one, run.config, str(run.out_dir.resolve()), str(runs_dir), cwd,
                             stop_event=stop.name, key=f"bedsim-run-{run.run_id}-{token}", pure=False): run
               for run in pending}

    def pass_on(signum: int) -> None:
        """The sweep was interrupted: set the stop event, from a thread of its own (the
        handler runs between two bytecodes of this one, which may be waiting on dask)."""
        threading.Thread(target=stop.set, name="bedsim-stop", daemon=True).start()

    with interrupt.on_interrupt(pass_on):
        for future in dask_completed(list(futures)):
            yield futures[future], future.result()


def _obtain_beds(pending: Sequence[SweptRun], runs_dir: Path, say: Say, progress) -> list[StoredBed]:
    """Every distinct bed the pending runs stand on (one per bed seed), each loaded, or
    settled and stored first, here, before any worker starts."""
    beds: dict[str, StoredBed] = {}
    for run in pending:
        key = normalised_toml(run.config.bed)
        if key not in beds:
            beds[key] = obtain_bed(run.config, runs_dir, say=say, progress=progress)
    return list(beds.values())


def longest_first(runs: Sequence[SweptRun]) -> list[SweptRun]:
    """``runs`` in the order to hand them to parallel workers, the longest first, so that
    no long run starts last and leaves the other workers idle: the most steps
    (duration / time_step) first, then the highest bed shear stress (the most moving
    grains); ties keep their sweep order. All runs of one sweep give their stress the
    same way (tau_star or shear_stress) over one bed material, so either orders them."""
    def cost(run: SweptRun) -> tuple[float, float]:
        flow = run.config.flow  # one sweep gives every run its stress the same way
        stress = flow.shear_stress if flow.shear_stress is not None else flow.tau_star
        return -round(run.config.run.duration / run.config.run.time_step), -stress
    return sorted(runs, key=cost)


def _number_text(value: Any) -> str:
    """A summary number for people (4 significant digits; None and NaN as nan)."""
    return "nan" if value is None else f"{value:.4g}"


def _stopped_text(folder: Path, outcomes: dict[str, RunOutcome], total: int, stopped: list[str]) -> str:
    """What an interrupted sweep keeps, for the one-line message."""
    finished = sum(outcome.status in ("done", "reused") for outcome in outcomes.values())
    text = f"sweep {folder} stopped with {finished} of {total} runs finished"
    return text + (f" ({'; '.join(stopped)})" if stopped else "")


def run_sweep(sweep: SweepConfig, runs: Sequence[SweptRun], *, workers: int = 1,
              scheduler: str | None = None, runs_dir: str | Path = "runs", say: Say = lambda _: None,
              bed_progress=None) -> list[RunOutcome]:
    """Run every unfinished run of ``runs`` (the expansion of ``sweep``); return the
    outcome of each, in the order of ``runs``.

    workers: 1 runs them in this process, more in that many spawned local processes;
    scheduler: the address of a dask.distributed scheduler to submit them to instead.
    runs_dir: where an inline bed is stored (runs_dir/beds). say gets a progress line
    as each run ends; bed_progress(done, total) reports settling a bed not stored yet.
    A run that fails (BedsimError) is reported as failed; the others go on.

    The sweep folder is locked while the runs go (a second sweep there is refused). A
    SIGINT or SIGTERM (under ``bedsim.interrupt.stops_cleanly``) stops the runs going
    at their next output interval, each with a checkpoint, starts no other, and raises
    ``Interrupted``; running the sweep again finishes it.
    """
    folder = sweep.folder()
    check_sweep_folder(sweep, folder, runs)
    total = len(runs)
    outcomes: dict[str, RunOutcome] = {}
    started = time.monotonic()
    ran_now = [0]

    def progress_text() -> str:
        """E.g. "3/10, 30%, 5 min 02 s, about 11 min 44 s left": the time left from the
        mean wall time of the runs done in this call."""
        text = f"{len(outcomes)}/{total}, {len(outcomes) / total:.0%}"
        if ran_now[0]:
            elapsed = time.monotonic() - started
            text += f", {format_seconds(elapsed)}"
            if len(outcomes) < total:
                text += f", about {format_seconds(elapsed / ran_now[0] * (total - len(outcomes)))} left"
        return text

    def report(outcome: RunOutcome) -> None:
        outcomes[outcome.run.run_id] = outcome
        if outcome.status != "reused":
            ran_now[0] += 1
        shown = swept_text(outcome.run.swept)
        where = f"run {outcome.run.run_id}" + (f" ({shown})" if shown else "")
        if outcome.status == "failed":
            detail = f"failed: {outcome.error}"
        else:
            summary = outcome.summary or {}
            detail = (("finished before" if outcome.status == "reused" else "done")
                      + f": phi_mean = {_number_text(summary.get('phi_mean'))}"
                      + f", phi_stderr = {_number_text(summary.get('phi_stderr'))}")
        say(f"bedsim: sweep {progress_text()}: {where} {detail}")

    pending = []
    for run in runs:
        finished = run.out_dir / SUMMARY_FILE
        if finished.exists():
            report(RunOutcome(run, "reused", json.loads(finished.read_text(encoding="utf-8"))))
        else:
            pending.append(run)
    runs_dir = Path(runs_dir).resolve()
    cwd = str(Path.cwd().resolve())
    if not pending:
        with _claimed_sweep_folder(sweep, folder, runs):
            return [outcomes[run.run_id] for run in runs]
    client = _dask_client(scheduler) if scheduler is not None else None
    stopped: list[str] = []
    try:
        beds = _obtain_beds(pending, runs_dir, say, bed_progress)
        with _claimed_sweep_folder(sweep, folder, runs):
            local = workers > 1 and len(pending) > 1
            if client is not None or local:
                warm_every_scene(pending, beds[0])
                ordered = longest_first(pending)
            interrupt.check(lambda: _stopped_text(folder, outcomes, total, stopped))  # before any run
            if client is not None:
                results = _on_dask(ordered, client, runs_dir, cwd)
            elif local:
                results = _in_local_processes(ordered, workers, runs_dir, cwd)
            else:
                results = _in_this_process(pending, runs_dir, cwd, say)
            for run, (status, value) in results:
                if status == "interrupted" and interrupt.requested() is not None:
                    if value != "not started":
                        stopped.append(f"run {run.run_id} {value}")
                    if client is None and not local:
                        break  # in this process: start no other run
                    continue
                if status == "interrupted":  # a worker was sent SIGTERM alone
                    value = f"stopped by SIGTERM ({value})"
                report(RunOutcome(run, "done", value) if status == "done"
                       else RunOutcome(run, "failed", error=value))
            interrupt.check(lambda: _stopped_text(folder, outcomes, total, stopped))
    finally:
        if client is not None:
            client.close()
    return [outcomes[run.run_id] for run in runs]
