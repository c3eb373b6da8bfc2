"""The cost of one ``arm3dof_step``: a harness compiled against the exported header.

The harness (C99 + POSIX ``clock_gettime``) calls ``arm3dof_step`` ``calls`` times on inputs
that change every call (so nothing is hoisted out of the loop), ``repeats`` times, and
prints the nanoseconds per call of each repeat; :func:`bench` returns the median and the
fastest. It is compiled with ``-O2 -ffp-contract=off`` (:data:`~.compile.FLAGS`), as
arm3dof builds the controller, for this machine's default target.
"""

from __future__ import annotations

import statistics
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .compile import FLAGS, build_program
from .law import ExportError

__all__ = ["HARNESS", "BenchResult", "bench"]

HARNESS = r"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "arm3dof_controller.h"

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

int main(int argc, char **argv) {
  long calls = argc > 1 ? atol(argv[1]) : 100000, k;
  int repeats = argc > 2 ? atoi(argv[2]) : 7, r, j;
  double q[ARM3DOF_NV], v[ARM3DOF_NV], qr[ARM3DOF_NV], vr[ARM3DOF_NV], ar[ARM3DOF_NV];
  double u[ARM3DOF_NV], sink = 0.;
  arm3dof_state s;
  for (j = 0; j < ARM3DOF_NV; ++j) {
    q[j] = 0.1 * (j + 1); v[j] = 0.01 * j; qr[j] = 0.2; vr[j] = 0.; ar[j] = 0.;
  }
  for (r = 0; r < repeats; ++r) {
    double t0;
    arm3dof_init(&s);
    t0 = now();
    for (k = 0; k < calls; ++k) {
      q[k % ARM3DOF_NV] += 1e-9;
      arm3dof_step(&s, q, v, qr, vr, ar, u);
      sink += u[0];
    }
    printf("%.3f\n", (now() - t0) / (double)calls);
  }
  fprintf(stderr, "%g\n", sink);
  return 0;
}
"""


@dataclass(frozen=True)
class BenchResult:
    """Nanoseconds per ``arm3dof_step``: the median and the fastest of the repeats."""

    median_ns: float
    min_ns: float
    calls: int
    repeats: int


def bench(folder: Path, calls: int = 100_000, repeats: int = 7) -> BenchResult:
    """Time ``folder``'s exported controller (the harness in a temporary directory).

    Raises:
        ExportError: it does not compile or the harness fails.
    """
    folder = Path(folder)
    with tempfile.TemporaryDirectory(prefix="arm3dof-bench-") as tmp:
        work = Path(tmp)
        (work / "bench.c").write_text(HARNESS)
        exe = build_program(folder, [work / "bench.c", folder / "arm3dof_controller.c"],
                            work / "bench", flags=("-std=c99", *FLAGS))
        proc = subprocess.run([str(exe), str(calls), str(repeats)], capture_output=True,
                              text=True, timeout=600, check=False)
    if proc.returncode != 0:
        raise ExportError(f"the benchmark harness failed ({proc.returncode})")
    ns = [float(x) for x in proc.stdout.split()]
    return BenchResult(statistics.median(ns), min(ns), calls, repeats)
