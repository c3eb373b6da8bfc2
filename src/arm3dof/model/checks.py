"""Cross-check a robot's Pinocchio model: closed forms, structural identities, kinematics.

:func:`cross_check` draws seeded random states and measures, for **any** robot:

* ``M symmetric`` — the inertia matrix assembled column by column from RNEA
  (``M e_i = rnea(q, 0, e_i) − G``, which does not symmetrise anything) is symmetric;
* ``M: CRBA == RNEA`` — CRBA's ``M`` equals those RNEA columns;
* ``M positive definite`` — the smallest eigenvalue of ``M`` is positive (see *singular
  states* below), with the conditioning ``cond(M) = λmax / λmin`` reported beside it;
* ``Mdot - 2C skew`` — ``Ṁ − 2C`` is skew-symmetric, where ``Ṁ = d/dt M(q + t v)`` comes from
  a fourth-order central finite difference of CRBA along ``v`` (not from ``C + Cᵀ``, which
  would make the check a tautology) and ``C`` is ``computeCoriolisMatrix``;
* ``C(q,v)w polarisation`` — ``[h(q, v+w) − h(q, v−w)] / 4`` with ``h(q, v) = rnea(q, v, 0) −
  G(q)`` (:meth:`Dynamics.coriolis_times`) equals ``computeCoriolisMatrix · w``.

and, when the robot's preset (:func:`arm3dof.presets.preset_for`) has a closed-form model,
the comparisons its ``checks`` hook makes on the same states (for the thesis arm,
:mod:`arm3dof.thesis.crosscheck`: ``M``, ``C``, ``C·v``, ``G``, ABA and the tool placement
against the closed forms of ``docs/model.md``). A hook is called as ``hook(robot, dyn,
sample)`` with the :class:`Dynamics` and the :class:`Sample` and returns
:class:`ClosedFormChecks` (or None: no closed form for this robot); its items come first.

**Errors.** Dynamic quantities are compared by a *relative error with a floor of one*: for
each state ``b``, ``e_b = max|X_b − Y_b| / max(1, max|Y_b|)`` (the ``1`` in the quantity's SI
unit: kg·m², N·m·s, N·m, rad/s²), where ``Y`` is the reference (analytic model, or the
right-hand side of the identity); the reported value is ``max_b e_b``. Values near zero are
thus compared absolutely, large ones relatively. Kinematic differences are absolute [m] and
[-] (rotation matrix entries).

**Random states.** ``q`` is uniform within the joint limits where they are finite and
non-degenerate (``lower < upper``), and in ``[−π, π]`` otherwise (unbounded or continuous
joints, which Pinocchio represents by ``(cos, sin)``, are integrated from neutral); ``v`` and
``w`` are uniform in ``[−v_max, v_max]`` [rad/s or m/s]; ``τ`` is uniform in ``[−20, 20]``
N·m (for a closed form's forward dynamics).

**Singular states.** ``M`` may be singular at some states (the thesis's point-mass arm: its
``m11`` vanishes when the arm stands vertical over its base). A state is *numerically singular* when
``|λmin| ≤ SINGULAR_RCOND · λmax`` (``cond(M) ≥ 1e10``). Such states are not failures: they
are counted and noted, left out of the positive-definiteness verdict and of the ABA
comparison (forward dynamics is undefined there), and still take part in every other check
(``M``, ``C``, ``G`` and the identities are well defined at a singular ``M``). The positive
definiteness check fails on an *indefinite* ``M`` (``λmin < −SINGULAR_RCOND · λmax``), or when
every state is singular. ``cond(M)`` is reported over all states (``inf`` where ``λmin ≤ 0``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError
from ..presets import preset_for
from ..robots import Robot
from .dynamics import Dynamics

__all__ = [
    "SINGULAR_RCOND",
    "TOL_IDENTITY",
    "TOL_SKEW",
    "CheckItem",
    "CheckReport",
    "ClosedFormChecks",
    "Sample",
    "cross_check",
    "error_item",
    "rel_error",
    "singular_note",
]

#: Relative tolerance of exact identities (symmetry, CRBA vs RNEA, polarisation).
TOL_IDENTITY = 1e-10
#: Relative tolerance of the skew-symmetry of ``Ṁ − 2C`` (``Ṁ`` by finite differences).
TOL_SKEW = 1e-8
#: ``M`` is numerically singular when ``|λmin| ≤ SINGULAR_RCOND · λmax``.
SINGULAR_RCOND = 1e-10

#: Step of the finite difference of ``M`` along ``v``, as a joint displacement [rad].
_FD_STEP = 1e-3
#: Range of the random torques of the forward-dynamics comparison [N·m].
_TAU_MAX = 20.0


@dataclass(frozen=True)
class CheckItem:
    """One named check of a :class:`CheckReport`.

    Attributes:
        name: short name of the check (stable: tests and the CLI look items up by it).
        value: the measured quantity (usually the largest relative error over the states).
        tolerance: the bound ``value`` is compared with.
        relation: ``"<="`` when the check passes for ``value <= tolerance`` (errors),
            ``">="`` when it passes for ``value >= tolerance`` (eigenvalue bounds).
        passed: the verdict (a NaN value never passes).
        note: what was measured, in which unit, and which states were left out.
    """

    name: str
    value: float
    tolerance: float
    relation: Literal["<=", ">="]
    passed: bool
    note: str = ""


@dataclass(frozen=True)
class Sample:
    """The states of a check and Pinocchio's quantities at them, as a closed-form hook sees
    them: ``q`` (B, nq), ``v``, ``w``, ``tau`` (B, nv); ``m`` (B, nv, nv) [kg·m²], ``c``
    (B, nv, nv) [N·m·s] at ``(q, v)``, ``g`` (B, nv) [N·m]; ``singular`` (B,) bool, the
    states where ``M`` is numerically singular (leave them out of forward dynamics)."""

    q: np.ndarray
    v: np.ndarray
    w: np.ndarray
    tau: np.ndarray
    m: np.ndarray
    c: np.ndarray
    g: np.ndarray
    singular: np.ndarray


@dataclass(frozen=True)
class ClosedFormChecks:
    """What a preset's closed-form hook found: the model's short name (``"point_mass"``),
    its description for the table's header, and its checks."""

    model: str
    description: str
    items: tuple[CheckItem, ...]


@dataclass(frozen=True)
class CheckReport:
    """The result of :func:`cross_check`.

    Attributes:
        robot: name of the robot checked.
        n_states: number of states checked (the random ones plus any ``extra_q``).
        seed: seed of the random states.
        analytic_model: the closed-form model's short name (the thesis arm:
            ``"point_mass"`` or ``"rods"``), or None (no closed form).
        items: the checks, in the order they were run.
        cond_min: smallest ``cond(M) = λmax / λmin`` over the states.
        cond_median: median ``cond(M)``.
        cond_max: largest ``cond(M)`` (``inf`` when some ``M`` is singular).
        n_singular: states where ``M`` is numerically singular (see the module docstring).
        closed_form: the closed-form model in words ("" when there is none).
    """

    robot: str
    n_states: int
    seed: int
    analytic_model: str | None
    items: tuple[CheckItem, ...]
    cond_min: float
    cond_median: float
    cond_max: float
    n_singular: int
    closed_form: str = ""

    @property
    def passed(self) -> bool:
        """True when every check passed (and there was at least one)."""
        return bool(self.items) and all(item.passed for item in self.items)

    @property
    def failed(self) -> tuple[CheckItem, ...]:
        """The checks that did not pass."""
        return tuple(item for item in self.items if not item.passed)

    def item(self, name: str) -> CheckItem:
        """The check called ``name``.

        Raises:
            KeyError: no check has that name (the message lists the names).
        """
        for it in self.items:
            if it.name == name:
                return it
        raise KeyError(f"no check {name!r}; checks: {[it.name for it in self.items]}")

    def format_table(self) -> str:
        """A plain-text (ASCII) table of the checks, the conditioning of M and the verdict."""
        model = self.closed_form or "none (structural checks only)"
        header = ("check", "measured", "tolerance", "result", "note")
        rows = [
            (
                it.name,
                f"{it.value:.3e}",
                f"{it.relation} {it.tolerance:.0e}",
                "PASS" if it.passed else "FAIL",
                it.note,
            )
            for it in self.items
        ]
        widths = [max(len(r[i]) for r in [header, *rows]) for i in range(4)]

        def line(r: tuple[str, ...]) -> str:
            cells = [r[i].ljust(widths[i]) for i in range(4)]
            return "  ".join([*cells, r[4]]).rstrip()

        n_pass = sum(it.passed for it in self.items)
        out = [
            f"{self.robot}: cross-check of the Pinocchio model on {self.n_states} states "
            f"(seeded random, seed {self.seed})",
            f"analytic model: {model}",
            "",
            line(header),
            line(tuple("-" * w for w in widths) + ("-" * 4,)),
            *(line(r) for r in rows),
            "",
            f"cond(M): min {self.cond_min:.3g}, median {self.cond_median:.3g}, "
            f"max {self.cond_max:.3g}; numerically singular M (|lambda_min| <= "
            f"{SINGULAR_RCOND:.0e} lambda_max): {self.n_singular} of {self.n_states} states",
            "relative error = max|diff| / max(1, max|reference|) per state, max over states",
            f"result: {'PASS' if self.passed else 'FAIL'} ({n_pass}/{len(self.items)} checks)",
        ]
        return "\n".join(out)


# -- helpers ------------------------------------------------------------------------------
def rel_error(x: np.ndarray, ref: np.ndarray) -> float:
    """``max_b max|x_b − ref_b| / max(1, max|ref_b|)`` over a batch (first axis)."""
    b = x.shape[0]
    if b == 0:
        return 0.0
    diff = np.abs(x - ref).reshape(b, -1).max(axis=1)
    scale = np.maximum(1.0, np.abs(ref).reshape(b, -1).max(axis=1))
    err = diff / scale
    return float(np.nan if np.isnan(err).any() else err.max())


def error_item(name: str, value: float, tol: float, note: str, ok: bool = True) -> CheckItem:
    """An ``error <= tol`` check (NaN fails); ``ok=False`` forces a failure."""
    return CheckItem(name, float(value), tol, "<=", bool(ok and value <= tol), note)


def _sample_ranges(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Per-DOF sampling ranges in the tangent space at the neutral configuration, (nv,) each."""
    model = robot.model
    lo, hi = np.full(robot.nv, -np.pi), np.full(robot.nv, np.pi)
    lower, upper = robot.lower, robot.upper
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq != joint.nv:  # unbounded revolute joints: (cos, sin), sample the angle
            continue
        for k in range(joint.nv):
            a, b = lower[joint.idx_q + k], upper[joint.idx_q + k]
            if np.isfinite(a) and np.isfinite(b) and a < b:
                lo[joint.idx_v + k], hi[joint.idx_v + k] = a, b
    return lo, hi


def _integrate(model: pin.Model, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """``q ⊕ dv`` on a batch, (B, nq); a plain sum when ``nq == nv`` (a vector space)."""
    if model.nq == model.nv:
        return q + dv
    return np.array([pin.integrate(model, qb, db) for qb, db in zip(q, dv, strict=True)])


def _sample_states(
    robot: Robot, n_states: int, seed: int, v_max: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Seeded random ``q`` (B, nq), ``v``, ``w`` (B, nv) and ``τ`` (B, nv)."""
    rng = np.random.default_rng(seed)
    lo, hi = _sample_ranges(robot)
    dq = rng.uniform(lo, hi, size=(n_states, robot.nv))
    q0 = np.broadcast_to(robot.neutral(), (n_states, robot.nq))
    q = _integrate(robot.model, np.array(q0), dq)
    v = rng.uniform(-v_max, v_max, size=(n_states, robot.nv))
    w = rng.uniform(-v_max, v_max, size=(n_states, robot.nv))
    tau = rng.uniform(-_TAU_MAX, _TAU_MAX, size=(n_states, robot.nv))
    return q, v, w, tau


def _mass_matrix_rnea(dyn: Dynamics, q: np.ndarray, g: np.ndarray) -> np.ndarray:
    """``M`` column by column from RNEA, ``M e_i = rnea(q, 0, e_i) − G``, (B, nv, nv)."""
    b, n = q.shape[0], dyn.nv
    qq = np.repeat(q, n, axis=0)  # (B·n, nq): state b repeated n times
    acc = np.tile(np.eye(n), (b, 1))  # (B·n, nv): unit accelerations
    cols = dyn.rnea(qq, np.zeros_like(acc), acc) - np.repeat(g, n, axis=0)
    return cols.reshape(b, n, n).transpose(0, 2, 1)  # [b, row, col]


def _mass_matrix_rate(dyn: Dynamics, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``Ṁ = d/dt M(q ⊕ t v)`` at ``t = 0`` by a 4th-order central difference, (B, nv, nv)."""
    h = _FD_STEP / np.maximum(1.0, np.abs(v).max(axis=1))  # (B,) [s]
    hv = h[:, None] * v

    def m_at(k: float) -> np.ndarray:
        return dyn.mass_matrix(_integrate(dyn.model, q, k * hv))

    num = -m_at(2.0) + 8.0 * m_at(1.0) - 8.0 * m_at(-1.0) + m_at(-2.0)
    return num / (12.0 * h[:, None, None])


# -- the check ----------------------------------------------------------------------------
def cross_check(
    robot: Robot,
    n_states: int = 1000,
    seed: int = 0,
    *,
    v_max: float = 5.0,
    extra_q: np.ndarray | None = None,
) -> CheckReport:
    """Check a robot's Pinocchio model on seeded random states (see the module docstring).

    Args:
        robot: the robot to check; one whose preset has a closed-form model is also
            compared with it (the thesis arm: :mod:`arm3dof.thesis.crosscheck`).
        n_states: number of random states (at least 1).
        seed: seed of :func:`numpy.random.default_rng`.
        v_max: bound of the random velocities ``v`` and ``w`` [rad/s or m/s].
        extra_q: configurations (k, nq) checked in addition to the random ones, e.g. a known
            singular pose; their ``v``, ``w``, ``τ`` are drawn like the others.

    Returns:
        A :class:`CheckReport`; ``report.passed`` is the verdict, ``report.format_table()``
        the printable table.

    Raises:
        ValueError: ``n_states < 1``, ``v_max <= 0`` or ``extra_q`` of the wrong shape.
    """
    if n_states < 1:
        raise ConfigError(f"n_states must be >= 1, got {n_states}")
    if not v_max > 0:
        raise ConfigError(f"v_max must be > 0, got {v_max}")
    q, v, w, tau = _sample_states(robot, n_states, seed, v_max)
    if extra_q is not None:
        extra = np.atleast_2d(np.asarray(extra_q, dtype=float))
        if extra.shape[1:] != (robot.nq,):
            raise ValueError(f"extra_q must have shape (k, {robot.nq}), got {extra.shape}")
        _, v2, w2, tau2 = _sample_states(robot, extra.shape[0], seed + 1, v_max)
        q, v, w, tau = (np.vstack(p) for p in ((q, extra), (v, v2), (w, w2), (tau, tau2)))
    n = q.shape[0]
    dyn = Dynamics(robot)

    # Pinocchio quantities: (B, nv, nv) matrices, (B, nv) vectors.
    m = dyn.mass_matrix(q)
    c = dyn.coriolis_matrix(q, v)
    g = dyn.gravity(q)

    # Conditioning and singular states.
    eig = np.full((n, robot.nv), np.nan)  # ascending eigenvalues of M [kg·m²]
    good = np.isfinite(m).all(axis=(1, 2))
    eig[good] = np.linalg.eigvalsh(m[good])
    lmin, lmax = eig[:, 0], eig[:, -1]
    singular = np.abs(lmin) <= SINGULAR_RCOND * lmax
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(lmin > 0, lmax / np.where(lmin > 0, lmin, 1.0), np.inf)

    items: list[CheckItem] = []
    closed = _closed_form(robot, dyn, Sample(q, v, w, tau, m, c, g, singular))
    if closed is not None:
        items += closed.items
    items += _structural_items(dyn, q, v, w, m, c, g, lmin / lmax, singular)
    return CheckReport(
        robot=robot.name,
        n_states=n,
        seed=seed,
        analytic_model=None if closed is None else closed.model,
        items=tuple(items),
        cond_min=float(np.min(cond)),
        cond_median=float(np.median(cond)),
        cond_max=float(np.max(cond)),
        n_singular=int(singular.sum()),
        closed_form="" if closed is None else closed.description,
    )


def _closed_form(robot: Robot, dyn: Dynamics, sample: Sample) -> ClosedFormChecks | None:
    """The checks of the robot's preset's closed-form hook, or None."""
    preset = preset_for(robot)
    hook = preset.checks() if preset is not None else None
    return None if hook is None else hook(robot, dyn, sample)


def singular_note(singular: np.ndarray) -> str:
    """Words for the numerically singular states left out of a check ("" when none)."""
    k = int(singular.sum())
    return f"{k} numerically singular state(s) left out" if k else ""


def _structural_items(
    dyn: Dynamics,
    q: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    m: np.ndarray,
    c: np.ndarray,
    g: np.ndarray,
    rcond: np.ndarray,
    singular: np.ndarray,
) -> list[CheckItem]:
    """Identities every rigid-body model satisfies (no closed form needed)."""
    n = q.shape[0]
    m_rnea = _mass_matrix_rnea(dyn, q, g)

    note = "; ".join(filter(None, ["min lambda_min/lambda_max", singular_note(singular)]))
    pd_value = float(np.nan if np.isnan(rcond).any() else rcond.min())
    pd_ok = pd_value >= -SINGULAR_RCOND and not singular.all()

    n_mat = _mass_matrix_rate(dyn, q, v) - 2.0 * c  # should be skew, (B, nv, nv)
    scale = np.maximum(1.0, np.abs(n_mat + 2.0 * c).reshape(n, -1).max(axis=1))
    scale = np.maximum(scale, 2.0 * np.abs(c).reshape(n, -1).max(axis=1))
    skew = np.abs(n_mat + n_mat.transpose(0, 2, 1)).reshape(n, -1).max(axis=1) / scale
    skew_err = float(np.nan if np.isnan(skew).any() else skew.max())

    cw_rnea = dyn.coriolis_times(q, v, w)
    cw_mat = np.einsum("bij,bj->bi", c, w)
    return [
        error_item(
            "M symmetric",
            rel_error(m_rnea, m_rnea.transpose(0, 2, 1)),
            TOL_IDENTITY,
            "relative error, M from RNEA columns vs its transpose",
        ),
        error_item(
            "M: CRBA == RNEA",
            rel_error(m, m_rnea),
            TOL_IDENTITY,
            "relative error, CRBA vs rnea(q,0,e_i) - G",
        ),
        CheckItem("M positive definite", pd_value, -SINGULAR_RCOND, ">=", bool(pd_ok), note),
        error_item(
            "Mdot - 2C skew",
            skew_err,
            TOL_SKEW,
            "max|N + N^T| / max(1, |Mdot|, 2|C|), Mdot by 4th-order FD of CRBA along v",
        ),
        error_item(
            "C(q,v)w polarisation",
            rel_error(cw_rnea, cw_mat),
            TOL_IDENTITY,
            "relative error, [h(v+w) - h(v-w)]/4 vs computeCoriolisMatrix w",
        ),
    ]
