"""Identification from simulated excitation runs on a changed plant (links 1.3× heavier,
friction 1.5×): the identified M(q) and G(q) against the true plant's, a realisable model
on every arm, and the files of the identify study."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import tomllib

from _identify import ARMS, CHANGE, FRICTION, excite_run, robot
from arm3dof.identify.fit import pseudo_inertia
from arm3dof.identify.run import identify, run_identify
from arm3dof.model.mismatch import plant_model
from arm3dof.robots import load_robot

#: The issue's target: relative Frobenius (M) and Euclidean (G) error, worst of the states.
TARGET = 0.03


def _model_of(r, pi):
    m = pin.Model(r.model)
    for j in range(1, m.njoints):
        m.inertias[j] = pin.Inertia.FromDynamicParameters(pi[10 * (j - 1): 10 * j])
    return m


def worst_errors(r, model, states=500, seed=0):
    """Worst relative error of M (Frobenius) and G (Euclidean) against the true plant."""
    true = plant_model(r, CHANGE)
    di, dt = model.createData(), true.createData()
    rng = np.random.default_rng(seed)
    worst_m = worst_g = 0.0
    for _ in range(states):
        q = rng.uniform(np.maximum(r.lower, -np.pi), np.minimum(r.upper, np.pi))
        mi, mt = pin.crba(model, di, q), pin.crba(true, dt, q)
        mi, mt = np.triu(mi) + np.triu(mi, 1).T, np.triu(mt) + np.triu(mt, 1).T
        gi = pin.computeGeneralizedGravity(model, di, q)
        gt = pin.computeGeneralizedGravity(true, dt, q)
        worst_m = max(worst_m, np.linalg.norm(mi - mt) / np.linalg.norm(mt))
        worst_g = max(worst_g, np.linalg.norm(gi - gt) / np.linalg.norm(gt))
    return worst_m, worst_g


@pytest.fixture(scope="module")
def noisy_run(tmp_path_factory):
    """The thesis arm's excitation, CTC on the changed plant, the controller's position
    noisy (σ = 10⁻⁴ rad) and the recorded positions quantised by a 16-bit encoder."""
    return excite_run("arm3dof", tmp_path_factory.mktemp("excite") / "run",
                      sensor_noise=1e-4, encoder_bits=16)


def test_thesis_arm_identified_within_three_percent(noisy_run, tmp_path):
    r = robot("arm3dof")
    res = run_identify(r, noisy_run, tmp_path / "id")
    worst_m, worst_g = worst_errors(r, _model_of(r, res.consistent.pi))
    print(f"worst relative error: M {worst_m:.4%}, G {worst_g:.4%}; "
          f"condition {res.condition:.3g}; fit {np.round(res.rel_rms, 4)}")
    assert worst_m < TARGET and worst_g < TARGET
    fv, fs = res.friction  # the plant's friction, 1.5× the thesis's
    assert np.allclose(fs, 1.5 * FRICTION[1], rtol=0.2)
    # the nominal model misses by the 30 % the plant changed
    nominal_m, nominal_g = worst_errors(r, r.model)
    assert nominal_m > 0.2 and nominal_g > 0.2
    # the URDF it wrote loads, same joints, and carries the identified bodies
    model = load_robot(urdf=tmp_path / "id" / "model.urdf")
    assert model.joint_names == r.joint_names
    assert worst_errors(r, model.model) == pytest.approx((worst_m, worst_g), rel=1e-6)
    table = tomllib.loads((tmp_path / "id" / "identified.toml").read_text())
    assert len(table["base_parameter"]) == res.base.rank
    assert table["fit"]["joints"] == r.joint_names
    assert (tmp_path / "id" / "torque_fit.png").stat().st_size > 1000


def test_validation_run_is_predicted(noisy_run, tmp_path):
    r = robot("arm3dof")
    other = excite_run("arm3dof", tmp_path / "validation", sensor_noise=1e-4, seed=7)
    res = identify(r, noisy_run, validate=other)
    assert res.validation_rel_rms is not None
    # joints 2 and 3 carry gravity and inertia: predicted to a few per cent
    assert np.all(res.validation_rel_rms[1:] < 0.05)


@pytest.mark.parametrize("name", ARMS)
def test_consistent_model_is_realisable(name, tmp_path):
    r = robot(name)
    run = excite_run(name, tmp_path / "run")
    res = identify(r, run)
    for b in range(r.nv):
        body = res.consistent.pi[10 * b: 10 * b + 10]
        assert body[0] > 0
        assert np.linalg.eigvalsh(pseudo_inertia(body))[0] > 0
    assert np.all(res.rel_rms[np.abs(res.data.tau).max(0) > 1.0] < 0.1)
    out = tmp_path / "id"
    run_identify(r, run, out)
    again = load_robot(urdf=out / "model.urdf", package_dirs=r.package_dirs)
    assert again.joint_names == r.joint_names
