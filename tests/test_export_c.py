"""The exported C as C: strict C99 on every listed arm, clean under AddressSanitizer and
UndefinedBehaviorSanitizer over a 10 s scenario, the cost of one call, and the C++17
wrapper compiled with g++ and run against the law's NumPy evaluation."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from arm3dof.controllers.ops import NumpyOps
from arm3dof.export.bench import bench
from arm3dof.export.compile import compile_check
from arm3dof.export.realtime import inputs, rehearse
from arm3dof.robots import available_robots
from test_export_sil import both, export_to, make, robot, setup_for

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
SANITIZE = ("-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined",
            "-fno-sanitize-recover=all", "-ffp-contract=off")


@pytest.mark.slow
@pytest.mark.parametrize("arm", [a for a in available_robots()
                                 if a not in ("arm3dof", "ur5", "panda")])
def test_strict_c99_on_every_listed_arm(tmp_path, arm):
    # arm3dof, ur5 and panda are compiled so for every law in test_export_sil.py
    rob, setup = setup_for(arm, duration=0.1)
    for law in ("istsmc", "ctc"):
        compile_check(export_to(tmp_path / law, law, rob, setup))


@pytest.mark.parametrize(("arm", "law", "duration"),
                         [("arm3dof", "asta", 10.0), ("panda", "istsmc", 0.5)])
def test_sanitizers_find_nothing(tmp_path, arm, law, duration):
    """The exported law and the plant step, built with ASan and UBSan (any finding aborts
    the program), run the scenario as fast as they can (period 0); the trajectory is the
    software-in-the-loop one."""
    rob, setup = setup_for(arm, "disturbance", duration=duration)
    folder = export_to(tmp_path / "ctrl", law, rob, setup)
    _, t, kw = inputs(folder, setup)
    rec = rehearse(folder, period_s=0.0, flags=SANITIZE, **kw)
    assert rec.q.shape == (t.size, rob.nv)
    _, sil = both(law, rob, setup, folder)
    assert np.abs(rec.q - sil.q[0]).max() <= 1e-9
    assert np.abs(rec.q[-1] - rec.q[0]).max() > 1e-3


def test_bench_reports_ns_per_call(tmp_path):
    rob, setup = setup_for("arm3dof", duration=0.1)
    r = bench(export_to(tmp_path / "ctrl", "stsmc", rob, setup), calls=20_000, repeats=3)
    assert 0 < r.min_ns <= r.median_ns
    assert r.median_ns < 100_000  # generous: the machine is shared; the report has figures


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++")
def test_cpp_wrapper(tmp_path):
    rob, setup = setup_for("arm3dof", duration=0.1)
    folder = export_to(tmp_path / "ctrl", "istsmc", rob, setup)
    q = np.array([0.3, -0.2, 0.5])
    v = np.array([0.1, 0.4, -0.3])
    (tmp_path / "main.cpp").write_text("""
#include <cstdio>
#include "arm3dof_controller.hpp"
int main() {
  arm3dof::Controller c;
  static_assert(arm3dof::Controller::nv == 3, "joints");
  arm3dof::Controller::Vector q{0.3, -0.2, 0.5}, v{0.1, 0.4, -0.3}, z{};
  for (int k = 0; k < 2; ++k) {
    auto u = c.step(q, v, z, z, z);
    std::printf("%.17g %.17g %.17g\\n", u[0], u[1], u[2]);
  }
  std::printf("%s\\n", arm3dof::Controller::version());
  return 0;
}
""")
    subprocess.run(["cc", "-std=c99", "-O2", "-ffp-contract=off", "-c",
                    str(folder / "arm3dof_controller.c"), "-o", str(tmp_path / "c.o")],
                   check=True)
    subprocess.run(["g++", "-std=c++17", "-Wall", "-Wextra", "-Werror", f"-I{folder}",
                    str(tmp_path / "main.cpp"), str(tmp_path / "c.o"), "-o",
                    str(tmp_path / "main"), "-lm"], check=True)
    out = subprocess.run([str(tmp_path / "main")], capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert out[-1].startswith("arm3dof ") and out[-1].endswith(" istsmc")
    ctrl = make("istsmc", rob, setup)
    ctrl.reset(setup.scenario.h, rob.wrap_mask())
    state = {k: np.asarray(x)[:1] for k, x in ctrl.initial_state().items()}
    gains = {k: ctrl.gains[k][:1] for k in ctrl.gain_names}
    zero = np.zeros(3)
    for line in out[:2]:
        u, _, state = ctrl.control(NumpyOps(ctrl.model, 1), gains, state, q[None], v[None],
                                   zero, zero, zero)
        got = np.array([float(x) for x in line.split()])
        assert np.allclose(got, np.asarray(u).reshape(-1), rtol=1e-12, atol=1e-12)
    assert robot("arm3dof").nv == 3
