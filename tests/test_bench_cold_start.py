"""The cold-start benchmark (``bedsim.bench_cold_start``) compiles the steps it names:
each scene of its table is built over the suite's small bed and advanced (here from a
warm cache, so in moments), and the settling step settles its grains."""

import pytest

from bedsim.bench_cold_start import SCENES, SMALL_BED, compile_case
from bedsim.config.io import bed_spec_hash
from bedsim.config.models import SettleConfig

pytestmark = pytest.mark.contract


def test_the_benchmark_s_small_bed_is_the_suite_s(small_bed):
    assert bed_spec_hash(SettleConfig.model_validate(SMALL_BED)) == small_bed.bed_hash


COMPILED = {
    "settling step": {"settling": True},
    "transport step": {"coupled_flow": True, "impact_entrainment": True, "sheltering": True},
    "transport, no sheltering": {"coupled_flow": True, "impact_entrainment": True, "sheltering": False},
    "saltation scene": {"coupled_flow": False, "impact_entrainment": False, "sheltering": True},
}
"""What each case's step must contain: the table names four different steps."""


def test_the_scene_table_names_four_different_steps():
    assert set(SCENES) == set(COMPILED)


@pytest.mark.parametrize("case", sorted(SCENES))
def test_each_case_of_the_scene_table_compiles_and_runs_the_step_it_names(small_bed, case):
    assert compile_case(case, str(small_bed.path)) == COMPILED[case]


def test_a_timed_child_gets_an_empty_cache_of_its_own_and_the_helper_switch(tmp_path):
    from bedsim.bench_cold_start import _timed_child

    code = ("import os, pathlib; pathlib.Path('seen.txt').write_text("
            "os.environ['NUMBA_CACHE_DIR'] + ' ' + os.environ['BEDSIM_COMPILE_HELPER'])")
    timed = _timed_child(["-c", code], tmp_path, tmp_path, False, "a look")
    assert (tmp_path / "seen.txt").read_text() == f"{tmp_path / 'numba'} 0"
    assert timed["wall_s"] > 0.0 and timed["cpu_s"] >= 0.0
    with pytest.raises(SystemExit, match="a look failed"):
        _timed_child(["-c", "raise SystemExit(3)"], tmp_path, tmp_path, True, "a look")
