"""Every size a user controls is bounded before work starts, and the values that were a
traceback are one line.

The CLI cases run ``arm3dof.cli.main`` in-process and check one line on stderr, the exit
code, the time taken and an unchanged working directory (``refused`` of
``tests/_cases.py``, in the ``workdir`` of ``tests/conftest.py``).
"""

from __future__ import annotations

import numpy as np
import pytest

from _cases import refused

BOUNDS = [
    # (argv, exit code, a substring of the one error line)
    ("run in/scenario.toml --out out --substeps 1000000000", 3,
     "20 control periods × 1000000000 substeps is 2e+10 RK4 steps; at most 1e+07"),
    ("tune stsmc --backend numpy --out out --swarm 100000000", 3,
     "a swarm of 100000000 particles is too large; at most 1000"),
    ("tune stsmc --backend numpy --out out --swarm 1000 --duration 100", 3,
     "1000 particles × 10001 time steps × 3 joints is 30,003,000 recorded values; at most "
     "30,000,000 (about 2 GB)"),
    ("tune stsmc --backend numpy --out out --swarm 1000 --robust --samples 100", 3,
     "a robust swarm of 1000 particles × 100 plants (--samples) is 100000 plant models"),
    ("run in/scenario.toml --out out --threads 1000000000", 3,
     "threads must be at most 64, got 1000000000"),
    ("sweep step --out out --samples 100000000", 3,
     "100000000 samples are too many; at most 1000000"),
    ("sweep step --out out --samples 1000000 --chunk 1", 3,
     "1000000 chunk files; at most 100000"),
    ("sweep step --out out --samples 2000 --chunk 2000 --duration 100", 3,
     "2000 samples per chunk × 10001 time steps × 3 joints is 60,006,000 recorded values"),
    ("tune stsmc --backend numpy --out out --swarm 1000 --robust --samples 8", 3,
     "1000 particles × 8 plants (--samples) is 8000 plant models in one batch; at most 2000"),
    ("tune stsmc --backend numpy --out out --robust --samples 100000000000000000000", 3,
     "50 particles × 100000000000000000000 plants (--samples) is 5e+21 plant models"),
    ("sweep step --out out --chunk 9000 --samples 9000", 3,
     "a chunk of 9000 samples is 9000 plant models in one batch; at most 2000"),
    ("sweep step --out out --workers 1000000000", 3,
     "1000000000 worker processes are too many; at most 64"),
    # every draw of a sweep must be a plant change that is accepted (a 1e300 mass scale
    # was refused only by the first chunk, after the directory was made)
    ("sweep step --out out --samples 2 --mass-range 1e-300,1e300", 3,
     "mass_scale range must lie within [1e-06, 1e+06], got (1e-300, 1e+300)"),
    ("sweep step --out out --samples 2 --friction-range 1,1e7", 3,
     "friction_scale range must lie within [0, 1e+06], got (1, 1e+07)"),
    ("sweep step --out out --samples 2 --payload-max 1e7", 3,
     "payload_max must be <= 1e+06 kg"),
    ("check --states 1000000000", 3, "--states must be between 1 and 1000000"),
    ("check --states 1000000 --robot panda", 3,
     "4.9e+07 mass-matrix entries; at most 2e+07 (at most 408163 states on this arm)"),
    ("run in/big.toml --out out", 3, "larger than the 1000000 bytes allowed for a TOML file"),
    ("run in/scenario.toml --out out --urdf in/attributes.urdf", 3,
     "element <link> has 300001 attributes; at most 64 are allowed"),
]


@pytest.mark.parametrize(("argv", "code", "expect"), BOUNDS, ids=[b[0] for b in BOUNDS])
def test_every_size_is_bounded_before_work_starts(argv, code, expect, workdir, capfd):
    """3. The issue's hangs and gigabytes (--substeps 1e9 ran until killed, --swarm 1e5 asked
    pyswarms for 75 GB, --threads 1e9 was a MemoryError, an element of 300,000 attributes
    kept urdfdom busy for minutes): refused at once, before anything is created."""
    refused(argv, code, expect, capfd, workdir, seconds=20)


def test_a_long_scene_is_drawn_at_a_lower_frame_rate(caplog):
    from arm3dof.viz.scene.inputs import MAX_KEYFRAMES, _bounded_fps

    t = np.arange(1_000_001) * 1.0  # a 10⁶ s run
    with caplog.at_level("WARNING"):
        fps = _bounded_fps(t, 30.0, tracks=2, joints=3)
    assert (t[-1] * fps + 1) * 6 <= MAX_KEYFRAMES
    assert "keyframes; drawn at" in caplog.text
    assert _bounded_fps(np.arange(1001) * 0.01, 30.0, 2, 3) == 30.0


# -- one line where a traceback was --------------------------------------------------------
CLI_LINES = [
    ("run in/nested.toml --out out", 3, "nested too deeply to read"),
    ("run in/scenario.toml --out out --h 1e-320", 3,  # found by the CLI fuzz test
     "at h = 9.99989e-321 s is inf control periods; at most 1e+07 are allowed"),
    ("tune stsmc --backend numpy --out out --seed 4294967296", 2,
     "the seed must be < 2**32, got 4294967296"),
    ("tune stsmc --backend numpy --out out --statistic banana", 2,
     "expected 'mean' or a quantile in [0, 1], got 'banana'"),
    ("tune stsmc --backend numpy --out out --w nan", 2, "expected a finite number >= 0"),
    ("tune stsmc --backend numpy --out out --w inf", 2, "expected a finite number >= 0"),
    ("tune stsmc --backend numpy --out out --w -1", 2, "expected a finite number >= 0"),
    ("sweep step --samples 4 --out /proc/arm3dof-test/sw", 3,
     "cannot write the output directory /proc/arm3dof-test/sw"),
    ("tune stsmc --backend numpy --swarm 2 --iters 1 --out /proc/arm3dof-test/t", 3,
     "cannot write the output directory /proc/arm3dof-test/t"),
]


@pytest.mark.parametrize(("argv", "code", "expect"), CLI_LINES, ids=[c[0] for c in CLI_LINES])
def test_what_was_a_traceback_is_one_line(argv, code, expect, workdir, capfd):
    refused(argv, code, expect, capfd, workdir)
