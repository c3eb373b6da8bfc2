"""Shared helpers of the identification tests: simulated excitation runs, written as a run
directory's trajectory.csv, and CSV rewriting for the bad-input cases."""

from __future__ import annotations

import csv
import functools
from pathlib import Path

import numpy as np

from arm3dof import load_robot, run_experiment
from arm3dof.identify.excitation import design_excitation, excitation_scenario
from arm3dof.model.mismatch import PlantChange
from arm3dof.scenarios.scenario import scenario_from_dict
from arm3dof.studies.experiment import write_outputs

ARMS = ("arm3dof", "ur5", "panda")
#: The issue's plant: links 1.3× heavier, friction 1.5×.
CHANGE = PlantChange(mass_scale=1.3, friction_scale=1.5)
#: The thesis's friction coefficients (Fv [N·m·s/rad], Fs [N·m]) on the nominal plant.
FRICTION = (0.003, 0.04)


@functools.cache
def robot(name: str):
    return load_robot(name)


@functools.cache
def excitation(name: str, evaluations: int = 300):
    return design_excitation(robot(name), seed=0, evaluations=evaluations)


def excite_run(name: str, out: Path, *, evaluations: int = 300, sensor_noise: float = 0.0,
               encoder_bits: int = 0, seed: int = 0) -> Path:
    """Simulate CTC tracking the arm's excitation on the changed plant; write the run."""
    table = excitation_scenario(robot(name), excitation(name, evaluations), friction=FRICTION)
    if sensor_noise:
        table["sensor"] = {"noise": sensor_noise, "seed": seed}
    sc = scenario_from_dict(table, "excite")
    exp = run_experiment(robot(name), sc, ["ctc"], plant=CHANGE, backend="numpy")
    write_outputs(exp, out)
    if encoder_bits:
        res = 2 * np.pi / 2**encoder_bits
        rewrite(out / "trajectory.csv", lambda h, rows: (h, [
            [(repr(res * round(float(x) / res)) if h[i].startswith("q_")
              and not h[i].startswith("q_ref_") else x) for i, x in enumerate(r)]
            for r in rows]))
    return out


def read(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def rewrite(path: Path, change, dest: Path | None = None) -> Path:
    header, rows = read(path)
    header, rows = change(header, rows)
    dest = dest or path
    with dest.open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)
    return dest
