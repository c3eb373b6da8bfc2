"""No input to a public array function ends the process: the arrays are checked at the
boundary. Hypothesis draws arrays of any dtype, shape, order, alignment and writeability,
and non-arrays, for ``Dynamics``, ``PlantBatch`` and ``simulate``: each call gives a
result or a ``ConfigError`` naming the argument, never an abort or a warning; nonsense
options are refused likewise.
"""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from arm3dof import Friction, Step, get_controller, load_robot, simulate
from arm3dof.controllers.gains import load_gains
from arm3dof.exceptions import ConfigError
from arm3dof.model.batch import PlantBatch
from arm3dof.model.dynamics import Dynamics

PY = sys.executable
FUZZ = settings(max_examples=120, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                       HealthCheck.function_scoped_fixture])

ARM = load_robot("arm3dof")
DYN = Dynamics(ARM)
N = ARM.nv


DTYPES = [np.float64, np.float32, np.float16, np.longdouble, np.int64, np.int8, np.uint8,
          np.bool_, np.complex128, object, "U3", "S3", "datetime64[s]"]


@st.composite
def arrays(draw, rows: int | None = None) -> object:
    """Arrays of any dtype, shape, order, alignment and writeability, and non-arrays."""
    kind = draw(st.sampled_from(["array", "list", "scalar", "none", "text"]))
    if kind == "none":
        return None
    if kind == "text":
        return draw(st.text(max_size=4))
    if kind == "scalar":
        return draw(st.one_of(st.floats(), st.integers(-10, 10), st.booleans()))
    shape = draw(st.sampled_from([(N,), (1, N), (2, N), (0, N), (N, 1), (1, N + 1), (),
                                  (2, 2, N), (3, N)]))
    if rows is not None and draw(st.booleans()):
        shape = (rows, N)
    if kind == "list":
        return np.zeros(shape).tolist()
    dtype = draw(st.sampled_from(DTYPES))
    base = np.zeros(shape, dtype=float)
    value = draw(st.sampled_from([0.0, 1.0, np.nan, np.inf, -1e308]))
    base[...] = value
    try:
        with np.errstate(invalid="ignore", over="ignore"):
            arr = base.astype(dtype)
    except (TypeError, ValueError):
        arr = base
    layout = draw(st.sampled_from(["c", "f", "strided", "readonly", "unaligned"]))
    if layout == "f":
        arr = np.asfortranarray(arr)
    elif layout == "strided" and arr.ndim == 2:
        big = np.zeros((arr.shape[0] * 2, arr.shape[1] * 2), dtype=arr.dtype)
        arr = big[::2, ::2]
    elif layout == "readonly":
        arr = arr.copy()
        arr.flags.writeable = False
    elif layout == "unaligned" and arr.dtype == np.float64 and arr.size:
        buf = np.zeros(arr.size * 8 + 1, dtype=np.uint8)
        arr = np.frombuffer(buf.data, dtype=np.float64, count=arr.size, offset=1) \
            .reshape(arr.shape)
    return arr


def _call(fn, *args, **kwargs):
    """Call ``fn``: a result, or a ConfigError naming the argument; nothing else."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning or RuntimeWarning either
        try:
            return fn(*args, **kwargs)
        except ConfigError as exc:
            first = str(exc).split()[0]
            assert first in {"q", "v", "tau", "a", "w", "out", "q0", "v0", "wrap"} or \
                str(exc) == "the initial state must be finite", exc
            return None


@FUZZ
@given(which=st.sampled_from(["aba", "rnea", "coriolis_times"]), pos=st.integers(0, 2),
       bad=arrays(rows=2))
def test_dynamics_inputs_never_abort(which, pos, bad):
    args = [np.zeros((2, N)), np.zeros((2, N)), np.zeros((2, N))]
    args[pos] = bad
    result = _call(getattr(DYN, which), *args)
    if result is not None:
        assert result.dtype == np.float64 and result.shape[1] == N


@FUZZ
@given(which=st.sampled_from(["aba", "rnea"]), out=arrays(rows=2))
def test_dynamics_out_never_aborts(which, out):
    """The issue's abort: ``aba(q, v, tau, out=np.zeros((2, 3), np.float32))``."""
    q = np.zeros((2, N))
    result = _call(getattr(DYN, which), q, q, q, out=out)
    if result is not None and out is not None:
        assert result is out


@FUZZ
@given(which=st.sampled_from(["gravity", "mass_matrix"]), bad=arrays())
def test_dynamics_single_argument_never_aborts(which, bad):
    _call(getattr(DYN, which), bad)


def test_the_issues_abort_is_an_error_naming_out():
    with pytest.raises(ConfigError, match="out must have dtype float64, got float32"):
        DYN.aba(np.zeros(3), np.zeros(3), np.zeros(3), out=np.zeros((1, 3), np.float32))
    with pytest.raises(ConfigError, match="out must have shape"):
        DYN.aba(np.zeros(3), np.zeros(3), np.zeros(3), out=np.zeros((2, 3), np.float32)
                .astype(float))
    with pytest.raises(ConfigError, match="out must not share memory"):
        q = np.zeros((1, 3))
        DYN.aba(q, q, q, out=q)


def test_the_issues_abort_in_a_fresh_interpreter():
    code = ("import numpy as np\nfrom arm3dof import Dynamics, load_robot\n"
            "Dynamics(load_robot('arm3dof')).aba(np.zeros(3), np.zeros(3), np.zeros(3), "
            "out=np.zeros((2, 3), np.float32))\n")
    proc = subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr  # an exception, not SIGABRT (-6)
    assert "ConfigError: out must have dtype float64" in proc.stderr


@FUZZ
@given(bad=arrays(rows=2))
def test_plant_batch_inputs_never_abort(bad):
    batch = PlantBatch([ARM.model, ARM.model])
    _call(batch.aba, bad, np.zeros((2, N)), np.zeros((2, N)))


STSMC = get_controller("stsmc")


@FUZZ
@given(what=st.sampled_from(["q0", "v0", "wrap"]), bad=arrays(rows=2))
def test_simulate_inputs_never_abort(what, bad):
    gains = {g: np.ones((2, N)) for g in STSMC.gain_names}
    ctrl = STSMC(DYN, gains)
    kwargs = {"q0": np.zeros(N), "v0": None, "wrap": None, what: bad}
    _call(simulate, DYN, ctrl, Step(np.full(N, 0.1)), duration=0.05, h=0.01, **kwargs)


def test_simulate_refuses_nonsense_options():
    ctrl = STSMC(DYN, load_gains("thesis", STSMC.name))
    ref = Step(np.full(N, 0.1))
    with pytest.raises(ConfigError, match="on_divergence must be one of auto, raise, mark"):
        simulate(DYN, ctrl, ref, np.zeros(N), duration=0.05, on_divergence="explode")
    with pytest.raises(ConfigError, match="wrap must be 3 booleans"):
        simulate(DYN, ctrl, ref, np.zeros(N), duration=0.05, wrap=np.zeros(2, bool))
    with pytest.raises(ConfigError, match="backend must be one of"):
        simulate(DYN, ctrl, ref, np.zeros(N), duration=0.05, backend="gpu")
    with pytest.raises(ConfigError, match="max_speed must be a number > 0"):
        simulate(DYN, ctrl, ref, np.zeros(N), duration=0.05, max_speed=float("nan"))
    with pytest.raises(ConfigError, match="friction.viscous must be 1 or 3"):
        simulate(DYN, ctrl, ref, np.zeros(N), duration=0.05,
                 friction=Friction(viscous=(0.1, 0.1)))
    with pytest.raises(ConfigError, match="controller must be a Controller"):
        simulate(DYN, "stsmc", ref, np.zeros(N), duration=0.05)  # type: ignore[arg-type]


def test_dynamics_refuses_threads_out_of_range():
    with pytest.raises(ConfigError, match="threads must be at most 64, got 1000000000"):
        Dynamics(ARM, threads=1_000_000_000)
    with pytest.raises(ConfigError, match="threads must be an integer"):
        Dynamics(ARM, threads=2.5)  # type: ignore[arg-type]
