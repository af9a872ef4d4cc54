"""`bedsim settle` end to end: a small bed file that loads, the cache, and a killed settle."""

import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from bedsim.bed.store import read_bed
from bedsim.errors import BedFileError
from cli_helpers import COLD_START_S

pytestmark = pytest.mark.contract

SMALL = """[bed]
grain_count = {n}
length_x = 0.03
length_y = 0.03
seed = 3
[bed.settling]
batch_size = 50
"""


def bedsim(*args, cwd):
    return subprocess.run([sys.executable, "-m", "bedsim", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=COLD_START_S)


def first_line_with(stream, text: str, timeout_s: float) -> str:
    """The first line of ``stream`` holding ``text``, read in a thread so that a process
    that writes nothing cannot hang the test; "" after ``timeout_s``."""
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in stream], daemon=True).start()
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        try:
            line = lines.get(timeout=left)
        except queue.Empty:
            break
        if text in line:
            return line
    return ""


def test_settle_writes_a_bed_that_loads_and_is_reused_from_the_cache(tmp_path):
    (tmp_path / "small.toml").write_text(SMALL.format(n=200))
    first = bedsim("settle", "small.toml", "--json", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    report = json.loads(first.stdout)
    path = tmp_path / report["path"]
    assert path.parent == tmp_path / "runs" / "beds" and path.name == f"{report['bed_hash']}.nc"
    bed, attrs = read_bed(path, expected_hash=report["bed_hash"])
    assert bed.n_grains == 200 and report["diagnostics"]["n_unheld"] == 0
    assert np.all(bed.z >= 0.0)
    second = bedsim("settle", "small.toml", "--json", cwd=tmp_path)
    assert second.returncode == 0 and json.loads(second.stdout)["reused"] is True


def test_a_killed_settle_leaves_no_bed_file(tmp_path):
    (tmp_path / "big.toml").write_text(SMALL.format(n=20000).replace("0.03", "0.12"))
    proc = subprocess.Popen([sys.executable, "-m", "bedsim", "settle", "big.toml", "--out", "bed.nc"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = first_line_with(proc.stderr, "settling", COLD_START_S)
    time.sleep(1.0)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert "settling" in line, f"no progress line within {COLD_START_S:g} s"
    assert not (tmp_path / "bed.nc").exists()
    for leftover in tmp_path.iterdir():
        if leftover.suffix == ".nc" or ".tmp" in leftover.name:
            with pytest.raises(BedFileError):
                read_bed(leftover)
    assert not (tmp_path / "runs" / "beds").exists() or not any((tmp_path / "runs" / "beds").iterdir())
