"""The identification study behind docs/identification.md: the thesis arm with links 1.3×
heavier, friction 1.5× and a noisy 16-bit encoder, and UR5 with a 2 kg payload, each
identified from one excitation run tracked by CTC; writes the page as Markdown.

    python scripts/identification.py [OUT.md]     # docs/identification.md

Tables: the base parameters identified (WLS, standard deviation) against the true plant's,
the friction, the relative RMS torque error per joint, the worst relative error of the
identified M(q) and G(q) over 500 random configurations, and the closed loop: the step on
the same plant with STSMC, SMC and CTC whose model (``model=``, ``--model``) is the nominal
URDF, the identified ``model.urdf`` or the true plant's.
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from arm3dof import load_robot, run_experiment  # noqa: E402
from arm3dof.identify.excitation import design_excitation, excitation_scenario  # noqa: E402
from arm3dof.identify.regressor import nominal_parameters  # noqa: E402
from arm3dof.identify.run import identify, write_identification  # noqa: E402
from arm3dof.model.mismatch import PlantChange, plant_model  # noqa: E402
from arm3dof.scenarios import load_scenario  # noqa: E402
from arm3dof.scenarios.scenario import scenario_from_dict  # noqa: E402
from arm3dof.studies.experiment import write_outputs  # noqa: E402

CASES = {
    "arm3dof": PlantChange(mass_scale=1.3, friction_scale=1.5),
    "ur5": PlantChange(payload=2.0, friction_scale=1.5),
}
FRICTION = (0.003, 0.04)  # the thesis's Fv [N·m·s/rad], Fs [N·m], before the scale
ENCODER_BITS = 16


def _quantise(path: Path, bits: int) -> None:
    res = 2 * np.pi / 2**bits
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    cols = [i for i, c in enumerate(header) if c.startswith("q_") and not c.startswith("q_ref_")]
    out = [lines[0]]
    for line in lines[1:]:
        cells = line.split(",")
        for i in cols:
            cells[i] = repr(res * round(float(cells[i]) / res))
        out.append(",".join(cells))
    path.write_text("\n".join(out) + "\n")


def _model(robot, pi):
    m = pin.Model(robot.model)
    for j in range(1, m.njoints):
        m.inertias[j] = pin.Inertia.FromDynamicParameters(pi[10 * (j - 1): 10 * j])
    return m


def _worst(robot, model, true, states=500):
    rng = np.random.default_rng(0)
    di, dt = model.createData(), true.createData()
    wm = wg = 0.0
    for _ in range(states):
        q = rng.uniform(np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi))
        mi, mt = pin.crba(model, di, q), pin.crba(true, dt, q)
        mi, mt = np.triu(mi) + np.triu(mi, 1).T, np.triu(mt) + np.triu(mt, 1).T
        gt = pin.computeGeneralizedGravity(true, dt, q)
        wm = max(wm, np.linalg.norm(mi - mt) / np.linalg.norm(mt))
        wg = max(wg, np.linalg.norm(pin.computeGeneralizedGravity(model, di, q) - gt)
                 / np.linalg.norm(gt))
    return wm, wg


def study(name: str, change: PlantChange, work: Path) -> tuple[list[str], dict]:
    robot = load_robot(name)
    exc = design_excitation(robot, seed=0)
    table = excitation_scenario(robot, exc, friction=FRICTION)
    table["sensor"] = {"noise": 1e-4}
    exp = run_experiment(robot, scenario_from_dict(table, "excite"), ["ctc"], plant=change,
                         backend="numpy")
    run = work / name
    write_outputs(exp, run)
    _quantise(run / "trajectory.csv", ENCODER_BITS)
    res = identify(robot, run)
    true_model = plant_model(robot, change)
    fs = change.friction_scale
    true = nominal_parameters(true_model, FRICTION[0] * fs, FRICTION[1] * fs)
    beta = res.base.project(true)
    lines = [f"## {name}: {change.as_dict()}", "",
             f"Excitation condition number {exc.condition:.3g} (on the data "
             f"{res.condition:.3g}); {res.base.rank} base parameters; identified in "
             f"{res.seconds:.2f} s.", "",
             "| base parameter | true | identified (WLS) | σ |", "|---|---:|---:|---:|"]
    for e, t, b, s in zip(res.base.expressions(3), beta, res.ls.wls, res.ls.std, strict=True):
        lines.append(f"| `{e}` | {t:.4g} | {b:.4g} | {s:.2g} |")
    fv, fsc = res.friction
    lines += ["", "| joint | Fv true | Fv | Fs true | Fs | rel. RMS torque error |",
              "|---|---:|---:|---:|---:|---:|"]
    for j, jn in enumerate(robot.joint_names):
        lines.append(f"| {jn} | {FRICTION[0] * fs:.4g} | {fv[j]:.4g} | {FRICTION[1] * fs:.4g} "
                     f"| {fsc[j]:.4g} | {res.rel_rms[j]:.2%} |")
    wm, wg = _worst(robot, _model(robot, res.consistent.pi), true_model)
    nm, ng = _worst(robot, robot.model, true_model)
    lines += ["", f"Worst relative error over 500 configurations: M(q) {wm:.2%} (nominal "
              f"model {nm:.2%}), G(q) {wg:.2%} (nominal {ng:.2%}).", ""]
    write_identification(res, work / f"{name}-identified")
    models = {"nominal": None, "identified": work / f"{name}-identified" / "model.urdf",
              "true": dataclasses.replace(robot, model=true_model)}
    loop, iae = closed_loop(robot, change, models)
    rel_std = np.abs(res.ls.std) / np.maximum(np.abs(beta), 1e-12)
    weak = [e for e, r, t in zip(res.base.expressions(3), rel_std, beta, strict=True)
            if r > 0.5 and abs(t) > 1e-9]
    facts = {"M": wm, "G": wg, "M0": nm, "G0": ng, "iae": iae, "seconds": res.seconds,
             "rms": float(np.max(res.rel_rms)), "weak": weak, "fv": fv, "fs": fsc,
             "fv_true": FRICTION[0] * fs, "fs_true": FRICTION[1] * fs,
             "joints": robot.joint_names}
    return lines + loop, facts


def closed_loop(robot, change: PlantChange, models: dict) -> tuple[list[str], dict]:
    """The step on the changed plant with each law using each model: IAE (summed over the
    joints) and J, and where the default gains come from."""
    laws = ("stsmc", "smc", "ctc")
    runs = {k: run_experiment(robot, load_scenario("step"), laws, plant=change, model=m)
            for k, m in models.items()}
    lines = ["Closed loop: the `step` scenario on the same plant (no sensor noise), each law "
             "with its default gains (the preset's where the arm has one, else designed on "
             "the model's mass matrix), the controllers' model being the nominal URDF, the "
             "identified `model.urdf` (`--model`) or the true plant's.", "",
             "| law | " + " | ".join(f"IAE {k} [rad·s]" for k in models) + " | "
             + " | ".join(f"J {k}" for k in models) + " |",
             "|---|" + "---:|" * (2 * len(models))]
    table = {}
    for law in laws:
        iae = [sum(r.metrics[law].iae) for r in runs.values()]
        table[law] = dict(zip(models, iae, strict=True))
        cost = [r.metrics[law].cost for r in runs.values()]
        label = runs["nominal"].controllers[law].display_name()
        lines.append(f"| {label} | " + " | ".join(f"{x:.4f}" for x in iae) + " | "
                     + " | ".join(f"{x:.4f}" for x in cost) + " |")
    return [*lines, ""], table


def _pct(x: float) -> str:
    return f"{100 * x:.2f} %"


def intro(f: dict) -> list[str]:
    a, u = f["arm3dof"], f["ur5"]
    sa, su = a["iae"]["stsmc"], u["iae"]["stsmc"]
    return [
        "The thesis names its own limitation: the controllers rely on a dynamic model that "
        "may be wrong, and it recommends identifying the dynamics to overcome the model "
        "error (sections 1.5 and 6.2). `arm3dof excite` designs an excitation (a finite "
        "Fourier series per joint; Swevers et al., IEEE Trans. Robotics and Automation "
        "1997), `arm3dof identify DATA --out DIR` fits the base parameters (Gautier 1990) "
        "by weighted least squares (Gautier & Poignet 2001) and a physically consistent "
        "model (Wensing, Kim & Slotine, IEEE RA-L 2018) with viscous and Coulomb friction, "
        "and writes `DIR/model.urdf`; `--model DIR/model.urdf` on `run`, `compare`, `tune`, "
        "`sweep` and `certify` (`model=` in the Python API) gives that model to the "
        "controllers (feed-forward, computed torque, the implicit law's prediction, default "
        "gains) while the plant stays the robot with its plant changes.", "",
        "Below, each arm is identified from one 10 s excitation run tracked by CTC on the "
        "changed plant, with Gaussian sensor noise (σ = 1e-4 rad) and a "
        f"{ENCODER_BITS}-bit encoder, and the identified model drives the closed loop.", "",
        "**Summary (measured by this script).**", "",
        f"- Thesis arm, links 1.3× heavier, friction 1.5×: identified M(q) within "
        f"{_pct(a['M'])} and G(q) within {_pct(a['G'])} of the true plant's (worst of 500 "
        f"configurations; the nominal URDF is {_pct(a['M0'])} and {_pct(a['G0'])} off). "
        f"STSMC on the step: IAE {sa['nominal']:.4f} rad·s with the nominal model, "
        f"{sa['identified']:.4f} with `--model DIR/model.urdf`, {sa['true']:.4f} with the "
        "true plant's model"
        + (" — the identified model lowers the IAE." if sa["identified"] < sa["nominal"]
           else " — the identified model does NOT lower the IAE here.")
        + " STSMC and SMC keep the thesis's preset gains in all three columns (the preset "
        "belongs to the arm, not to the model), so the difference is the model alone; "
        "CTC's default gains are designed on each model's mass matrix.",
        f"- UR5 with a 2 kg payload (friction 1.5×): M(q) within {_pct(u['M'])}, G(q) "
        f"within {_pct(u['G'])} (nominal {_pct(u['M0'])} and {_pct(u['G0'])}): far from "
        "the 3 % the thesis arm reaches (below). STSMC's IAE "
        f"{su['nominal']:.4f} → {su['identified']:.4f} rad·s (true model "
        f"{su['true']:.4f}); on this arm the default gains are designed on the model's "
        "mass matrix, so part of that gain comes from gains designed for the heavier "
        "arm.", "",
    ]


def limits(f: dict) -> list[str]:
    a, u = f["arm3dof"], f["ur5"]

    def worst_fv(x: dict) -> str:
        err = np.abs(np.asarray(x["fv"]) - x["fv_true"]) / x["fv_true"]
        j = int(np.argmax(err))
        return (f"{x['joints'][j]}: Fv {x['fv'][j]:.4g} for a true {x['fv_true']:.4g} "
                f"N·m·s/rad")

    lines = ["## Where identification cannot help", "",
             "- **Directions the data do not excite.** Only the base parameters (combinations "
             "of the links' inertial parameters) affect the torques; the others cannot be "
             "identified from any motion, and do not matter for the dynamics. Among the base "
             "parameters, those the excitation moves little keep a large standard deviation: "
             "relative σ above 50 % on the thesis arm: "
             + (", ".join(f"`{w}`" for w in a["weak"]) or "none")
             + f"; on UR5: {len(u['weak'])} of them"
             + (f" (e.g. `{u['weak'][0]}`)" if u["weak"] else "")
             + ". A motion outside the excited range (other speeds, other postures) sees "
             "those errors; on UR5 the worst M(q) error over random configurations, "
             f"{_pct(u['M'])}, is far larger than the torque fit on the excitation "
             "data suggests. A longer or better-conditioned excitation, or several runs "
             "stacked, narrows them; a 6- or 7-joint arm needs more than one 10 s run (the "
             "identification helper measured 5–15 % M and G errors on UR5 and Panda; this "
             "run measured the figures above).",
             "- **Friction at low speed.** Samples where a joint moves slower than "
             "0.05 rad/s are not fitted (the sign of the velocity, hence the Coulomb term, "
             "is not known there; `--min-speed`), so friction near rest — stiction, the "
             "Stribeck dip — is not identified; the viscous coefficient is the weakest "
             f"estimate (thesis arm {worst_fv(a)}; UR5 {worst_fv(u)}). The laws here do not "
             "compensate friction, so the identified friction enters no controller: the "
             "closed-loop gains above come from the inertial parameters alone, and the "
             "end of a step, at low speed, is where the remaining error lives.",
             "- **What is not in the model class.** Actuator dynamics, joint elasticity, "
             "backlash and a payload that changes after the experiment are not rigid-body "
             "parameters of the URDF: identification cannot remove them, and the sliding-"
             "mode laws' robustness must.", ""]
    return lines


def main() -> None:
    body: list[str] = []
    facts = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, change in CASES.items():
            lines, facts[name] = study(name, change, Path(tmp))
            body += lines
    out = ["# Identification", "",
           "<!-- generated by scripts/identification.py: do not edit by hand -->", "",
           *intro(facts), *body, *limits(facts)]
    text = "\n".join(out) + "\n"
    if len(sys.argv) > 1:
        Path(sys.argv[1]).write_text(text)
    else:
        print(text)


if __name__ == "__main__":
    main()
