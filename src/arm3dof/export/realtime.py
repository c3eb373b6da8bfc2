"""The real-time rehearsal: the exported controller against the plant step in a fixed-rate
loop in C, with absolute deadlines (``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)``).

Each period the loop sleeps until its deadline, records how late it woke, calls
``arm3dof_step`` on the state (timed), then advances the plant over one period (timed
separately: on a robot this is where the driver sends the torque and the arm moves). A
period whose work ends after the next deadline is a missed deadline. This is the loop a
user replaces with the robot's driver (docs/export.md). It runs in real time: a 10 s
scenario takes 10 s.

:func:`rehearse` writes the program's inputs to a binary file, builds and runs it in a
temporary directory and returns the trajectory and the timing (:class:`Timing`).
"""

from __future__ import annotations

import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .compile import FLAGS, build_program
from .law import ExportError

__all__ = ["LOOP", "Rehearsal", "Timing", "inputs", "rehearse", "timing_of"]

LOOP = r"""#define _POSIX_C_SOURCE 200112L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "arm3dof_controller.h"

static long long ns_of(const struct timespec *t) {
  return (long long)t->tv_sec * 1000000000LL + t->tv_nsec;
}
static long long now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return ns_of(&t);
}

/* argv: in.bin out.bin T substeps P period_ns h */
int main(int argc, char **argv) {
  const int n = ARM3DOF_NV;
  int T, substeps, P, i, j;
  long long period, start, deadline;
  double h, *in, *out, *q, *v, *u, *uh, *qn, *vn;
  size_t count;
  FILE *f;
  arm3dof_state s;
  if (argc != 8) return 2;
  T = atoi(argv[3]); substeps = atoi(argv[4]); P = atoi(argv[5]);
  period = atoll(argv[6]); h = atof(argv[7]);
  count = (size_t)4 * T * n + 4 * (size_t)n + (size_t)P;
  in = (double *)malloc(sizeof(double) * count);
  out = (double *)malloc(sizeof(double) * ((size_t)3 * T * n + 3 * (size_t)T));
  q = (double *)malloc(sizeof(double) * 6 * (size_t)n);
  if (!in || !out || !q) return 3;
  v = q + n; u = q + 2 * n; uh = q + 3 * n; qn = q + 4 * n; vn = q + 5 * n;
  f = fopen(argv[1], "rb");
  if (!f || fread(in, sizeof(double), count, f) != count) return 4;
  fclose(f);
  {
    const double *qr = in, *vr = in + (size_t)T * n, *ar = in + 2 * (size_t)T * n;
    const double *td = in + 3 * (size_t)T * n, *rest = in + 4 * (size_t)T * n;
    const double *pp = rest + 2 * n, *fv = pp + P, *fs = fv + n;
    double *wake = out + 3 * (size_t)T * n, *comp = wake + T, *plant = comp + T;
    for (j = 0; j < n; ++j) { q[j] = rest[j]; v[j] = rest[n + j]; }
    arm3dof_init(&s);
    start = now_ns();
    deadline = start;
    for (i = 0; i < T; ++i) {
      struct timespec at;
      long long t0, t1, t2;
      size_t o = (size_t)i * n;
      deadline = start + (long long)i * period;
      at.tv_sec = (time_t)(deadline / 1000000000LL);
      at.tv_nsec = (long)(deadline % 1000000000LL);
      while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &at, NULL) != 0) {
      }
      t0 = now_ns();
      arm3dof_step(&s, q, v, qr + o, vr + o, ar + o, u);  /* the controller */
      t1 = now_ns();
      for (j = 0; j < n; ++j) {
        out[o + j] = q[j]; out[(size_t)T * n + o + j] = v[j];
        out[2 * (size_t)T * n + o + j] = u[j];
        uh[j] = u[j] - td[o + j];
      }
      /* the robot: here a driver would send u and read q, v at the next deadline */
      a3_plant_step(n, substeps, q, v, uh, h / substeps, pp, fv, fs, qn, vn);
      t2 = now_ns();
      wake[i] = (double)(t0 - start);
      comp[i] = (double)(t1 - t0);
      plant[i] = (double)(t2 - t1);
    }
  }
  f = fopen(argv[2], "wb");
  if (!f) return 5;
  fwrite(out, sizeof(double), (size_t)3 * T * n + 3 * (size_t)T, f);
  fclose(f);
  free(in); free(out); free(q);
  return 0;
}
"""


@dataclass(frozen=True)
class Timing:
    """The timing of a rehearsal [ns] (``as_dict`` for timing.json).

    Attributes:
        period_ns: the nominal period. jitter_*: the distribution of ``|actual period −
        nominal|`` between consecutive wake-ups. late_*: how late each wake-up was after
        its deadline. compute_*: ``arm3dof_step``'s time per call. plant_*: the plant
        step's. missed: periods whose work ended after the next deadline. steps: periods.
    """

    period_ns: float
    jitter_p50: float
    jitter_p99: float
    jitter_max: float
    late_p50: float
    late_p99: float
    late_max: float
    compute_p50: float
    compute_p99: float
    compute_max: float
    plant_p50: float
    plant_max: float
    missed: int
    steps: int

    def as_dict(self) -> dict[str, float | int]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class Rehearsal:
    """A rehearsal's record: q, v, u (T, n) and per period the wake-up time after the start,
    the controller's and the plant's time [ns], (T,) each; and its :class:`Timing`."""

    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    wake_ns: np.ndarray
    compute_ns: np.ndarray
    plant_ns: np.ndarray
    timing: Timing


def timing_of(wake: np.ndarray, compute: np.ndarray, plant: np.ndarray,
              period_ns: float) -> Timing:
    """The :class:`Timing` of the per-period records (ns)."""
    steps = wake.size
    deadlines = np.arange(steps) * period_ns
    late = wake - deadlines
    jitter = np.abs(np.diff(wake) - period_ns) if steps > 1 else np.zeros(1)
    done = wake + compute + plant
    missed = int(np.count_nonzero(done[:-1] > deadlines[1:]))
    pct = np.percentile
    return Timing(period_ns=float(period_ns), jitter_p50=float(pct(jitter, 50)),
                  jitter_p99=float(pct(jitter, 99)), jitter_max=float(jitter.max()),
                  late_p50=float(pct(late, 50)), late_p99=float(pct(late, 99)),
                  late_max=float(late.max()), compute_p50=float(pct(compute, 50)),
                  compute_p99=float(pct(compute, 99)), compute_max=float(compute.max()),
                  plant_p50=float(pct(plant, 50)), plant_max=float(plant.max()),
                  missed=missed, steps=steps)


def inputs(folder: Path, setup: Any) -> tuple[Any, np.ndarray, dict[str, Any]]:
    """``(scenario, t, kwargs of rehearse)`` for ``folder``'s controller on ``setup`` (a
    :class:`~arm3dof.scenarios.ResolvedScenario` at the exported period: its robot's
    fingerprint checked); the plant is the scenario's (friction, mismatch, disturbance).

    Raises:
        ExportError: another robot, or a scenario with an actuator lag or a sensor model.
    """
    from ..model.dynamics import Dynamics
    from ..native.loop import _friction, _params, _structure
    from ..robots.fingerprint import fingerprint_digest
    from .files import read_manifest
    from .plant import plant_source

    meta = read_manifest(folder)
    h = float(meta["h"])
    robot = setup.robot
    sc = setup.scenario
    if sc.actuator is not None or sc.sensor is not None:
        raise ExportError(f"{sc.name} has an actuator lag or a sensor model; the real-time "
                          "loop runs the plain plant")
    dyn = Dynamics(robot)
    if fingerprint_digest(dyn.model) != meta["robot"].get("fingerprint"):
        raise ExportError(f"{folder} was exported for another robot "
                          f"({meta['robot'].get('name')}, fingerprint differs) than {robot.name}")
    plant = dyn if setup.plant_model is None else Dynamics(setup.plant_model)
    n = robot.nv
    t = np.arange(round(sc.duration / h) + 1) * h
    q_ref, v_ref, a_ref = (np.ascontiguousarray(x, dtype=float) for x in sc.reference.sample(t))
    tau_d = (sc.disturbance.sample(t, n) if sc.disturbance is not None and
             sc.disturbance.active else None)
    fv, fs, smooth, eps, _ = _friction(plant, setup.friction, n)
    pp = _params([plant.model])
    plant_c = plant_source(_structure(dyn.model), smooth, eps if smooth else 1.0,
                           np.where(pp[0] == 0.0, 0.0, np.nan))
    v0 = np.zeros(n) if setup.v0 is None else np.asarray(setup.v0, dtype=float)
    return sc, t, {"plant_c": plant_c, "q_ref": q_ref, "v_ref": v_ref, "a_ref": a_ref,
                   "tau_d": tau_d, "q0": np.asarray(setup.q0, float), "v0": v0, "pp": pp[0],
                   "fv": fv[:n], "fs": fs[:n], "substeps": sc.substeps, "h": h}


def rehearse(folder: Path, plant_c: str, *, q_ref: np.ndarray, v_ref: np.ndarray,
             a_ref: np.ndarray, tau_d: np.ndarray | None, q0: np.ndarray, v0: np.ndarray,
             pp: np.ndarray, fv: np.ndarray, fs: np.ndarray, substeps: int, h: float,
             period_s: float, flags: tuple[str, ...] = FLAGS) -> Rehearsal:
    """Run ``folder``'s controller in real time against ``plant_c``
    (:func:`~.plant.plant_source`) for ``q_ref.shape[0]`` periods of ``period_s`` [s];
    the plant advances ``h`` [s] per period. ``flags``: the compiler's (the tests add
    sanitizers); a period of 0 runs as fast as it can.

    Raises:
        ExportError: it does not compile, or the loop fails.
    """
    steps, n = q_ref.shape
    td = np.zeros((steps, n)) if tau_d is None else np.asarray(tau_d, float).reshape(steps, n)
    data = np.concatenate([np.ravel(a) for a in (q_ref, v_ref, a_ref, td, q0, v0, pp, fv,
                                                 fs)]).astype("<f8")
    with tempfile.TemporaryDirectory(prefix="arm3dof-rt-") as tmp:
        work = Path(tmp)
        (work / "plant.h").write_text(plant_c)
        (work / "rt.c").write_text(LOOP.replace('#include "arm3dof_controller.h"',
                                                '#include "arm3dof_controller.h"\n'
                                                '#include "plant.h"'))
        exe = build_program(folder, [work / "rt.c", folder / "arm3dof_controller.c"],
                            work / "rt", flags=("-std=c99", f"-I{work}", *flags))
        (work / "in.bin").write_bytes(data.tobytes())
        period_ns = round(period_s * 1e9)
        proc = subprocess.run([str(exe), str(work / "in.bin"), str(work / "out.bin"),
                               str(steps), str(substeps), str(pp.size), str(period_ns),
                               repr(float(h))], capture_output=True, text=True,
                              timeout=steps * period_s + 600, check=False)
        if proc.returncode != 0:
            raise ExportError(f"the real-time loop failed ({proc.returncode})")
        raw = np.fromfile(work / "out.bin", dtype="<f8")
    tn = steps * n
    q, v, u = (raw[k * tn:(k + 1) * tn].reshape(steps, n) for k in range(3))
    wake, comp, plant = (raw[3 * tn + k * steps:3 * tn + (k + 1) * steps] for k in range(3))
    return Rehearsal(q, v, u, wake, comp, plant, timing_of(wake, comp, plant, period_ns))
