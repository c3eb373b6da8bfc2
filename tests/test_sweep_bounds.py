"""A sweep's work is bounded before it starts (the product samples × controllers × steps
and a chunk's recorded values, refused with the estimate), and the rate shown while it
runs is the summary's figure."""

from __future__ import annotations

import re
import shutil

import pytest

from _cli import cli
from _sweeps import one_line_error, urdf_with_mass
from arm3dof.exceptions import ConfigError
from arm3dof.robots import load_robot
from arm3dof.scenarios import load_scenario
from arm3dof.studies.sweep import plan_sweep, run_sweep
from arm3dof.studies.sweep.plan import MAX_CHUNK_VALUES, MAX_SWEEP_STEPS, check_work

BASE = ["sweep", "step", "--samples", "6", "--chunk", "2", "--duration", "0.3", "--seed", "4"]


# -- bounded work ----------------------------------------------------------------------------
@pytest.mark.parametrize(("argv", "words"), [
    (["--samples", "1000000", "--controllers", "pid,smc,stsmc,ctc,asta,istsmc",
      "--duration", "100"],
     "6 controllers × 10000 control steps × 1 substeps is 60,000,000,000 RK4 steps, about"),
    (["--samples", "1000000", "--duration", "10", "--substeps", "4"],
     "× 1000 control steps × 4 substeps is 12,000,000,000 RK4 steps"),
    (["--samples", "1000", "--chunk", "1000", "--duration", "40"],
     "a chunk of 1000 samples × 4001 time steps × 3 joints is 12,003,000 recorded values, "
     "about 1.8 GB while it runs"),
    (["--samples", "1000", "--chunk", "1000", "--duration", "40", "--workers", "2"],
     "3.6 GB for 2 processes"),
])
def test_a_sweep_too_large_is_refused_with_its_estimate(tmp_path, argv, words):
    out = tmp_path / "big"
    line = one_line_error(*cli(["sweep", "step", *argv, "--out", str(out)])[::2])
    assert words in line and "at most" in line
    assert not out.exists()


def test_check_work_bounds_the_product_not_each_factor():
    check_work(1_000_000, 3, 1000, 1, 64, 3)  # the largest default-sized sweep: allowed
    steps = 1_000_000  # each factor within its own bound, the product at the sweep's
    check_work(MAX_SWEEP_STEPS // steps, 1, steps, 1, 1, 3)
    with pytest.raises(ConfigError, match="RK4 steps, about .* in one process"):
        check_work(MAX_SWEEP_STEPS // steps + 1, 1, steps, 1, 1, 3)
    with pytest.raises(ConfigError, match="RK4 steps"):
        check_work(MAX_SWEEP_STEPS // steps // 2, 1, steps // 2, 5, 1, 3)  # substeps count
    check_work(1, 1, MAX_CHUNK_VALUES // 3 - 1, 1, 1, 3)
    with pytest.raises(ConfigError, match="recorded values"):
        check_work(1, 1, MAX_CHUNK_VALUES // 3, 1, 1, 3)
    # planning a sweep applies it before anything is built
    with pytest.raises(ConfigError, match="RK4 steps"):
        plan_sweep(load_robot("arm3dof"), load_scenario("step").with_options(duration=100.0),
                   ["pid", "smc", "stsmc", "ctc", "asta", "istsmc"], 1_000_000, 0)


# -- progress --------------------------------------------------------------------------------
def _rates(err: str, out: str) -> tuple[float, float, str]:
    bar = re.findall(r"(\d+)/(\d+) samples · ([\d.]+) samples/s", err)
    summary = re.search(r"simulated (\d+) samples in [\d.]+ s \(([\d.]+) samples/s", out)
    assert bar and summary, (err, out)
    return float(bar[-1][2]), float(summary.group(2)), f"{bar[-1][0]}/{bar[-1][1]}"


@pytest.mark.parametrize("deleted", [[], [2], [0, 2]], ids=["whole", "partial-last",
                                                            "two-with-partial"])
def test_the_progress_rate_is_the_summary_rate(tmp_path, deleted):
    """The progress line's rate disagreed with the summary's: the summary divided by the
    whole call (the summary and box plots included), the progress line counted every
    chunk as full (a resumed partial chunk twice as fast). Both are now this call's samples
    over the time from its start to its last chunk."""
    out = tmp_path / "p"
    argv = ["sweep", "step", "--samples", "10", "--chunk", "4", "--duration", "0.3",
            "--controllers", "smc"]
    code, stdout, err = cli([*argv, "--out", str(out)])
    assert code == 0, err
    if deleted:
        for c in deleted:
            next((out / "chunks").glob(f"chunk-{c:05d}-*.csv")).unlink()
        code, stdout, err = cli([*argv, "--resume", str(out)])
        assert code == 0, err
    bar, summary, have = _rates(err, stdout)
    assert have == "10/10"
    assert abs(bar - summary) <= 0.1 + 0.02 * summary, (bar, summary)
    computed = int(re.search(r"simulated (\d+) samples", stdout).group(1))  # type: ignore[union-attr]
    assert computed == {(): 10, (2,): 2, (0, 2): 6}[tuple(deleted)]


def test_the_summary_throughput_excludes_the_summary_and_plots(tmp_path):
    res = run_sweep(load_robot("arm3dof"), load_scenario("step").with_options(duration=0.3),
                    ["smc"], 4, 0, tmp_path / "t", chunk_size=2)
    assert 0 < res.simulated < res.elapsed
    assert res.throughput == res.computed_samples / res.simulated
    again = run_sweep(load_robot("arm3dof"), load_scenario("step").with_options(
        duration=0.3), ["smc"], 4, 0, tmp_path / "t", chunk_size=2, resume=True)
    assert again.computed_samples == 0 and again.simulated == 0
    assert again.throughput != again.throughput  # NaN: nothing simulated


def test_a_urdf_edited_between_two_sweeps_in_one_process_is_loaded_again(tmp_path):
    """A worker caches its robot by spec (the URDF's path); an edited file at that path was
    simulated from the cache, the old arm under the new model's digest. Each chunk now
    checks its worker's robot against the sweep's model digest and loads it again."""
    sc = load_scenario("step").with_options(duration=0.3)
    urdf = urdf_with_mass(tmp_path, "5.0")
    run_sweep(load_robot(urdf=urdf), sc, ["smc"], 4, 0, tmp_path / "a", chunk_size=2)
    text = urdf.read_text()
    cut = text.rindex('<mass value="5.0"/>')  # the last link's: it moves with every joint
    urdf.write_text(text[:cut] + '<mass value="1.0"/>' + text[cut + len('<mass value="5.0"/>'):])
    edited = run_sweep(load_robot(urdf=urdf), sc, ["smc"], 4, 0, tmp_path / "b",
                       chunk_size=2)
    fresh_dir = tmp_path / "fresh"
    fresh_dir.mkdir()
    other = fresh_dir / "otherarm.urdf"  # never loaded before: no cache
    shutil.copy(urdf, other)
    fresh = run_sweep(load_robot(urdf=other), sc, ["smc"], 4, 0, tmp_path / "c",
                      chunk_size=2)
    first = (tmp_path / "a" / "samples.csv").read_bytes()
    assert edited.files["samples.csv"].read_bytes() == fresh.files["samples.csv"].read_bytes()
    assert edited.files["samples.csv"].read_bytes() != first
