"""Rigid-body dynamics of a Pinocchio model as CasADi SX expressions, inertias symbolic.

:class:`Structure` bakes the kinematic structure of a serial (or branched) arm into the
expressions as numbers -- joint kinds and axes, joint placements, parents, gravity -- and
takes the inertial parameters of every body as a symbolic input ``p`` (see
:func:`inertial_params`), so one generated function serves any mass, centre-of-mass or
inertia change of the same arm without rebuilding.

The algorithms are the recursive Newton-Euler algorithm (inverse dynamics), the composite
rigid-body algorithm (mass matrix) and the articulated-body algorithm (forward dynamics in
O(n)) of R. Featherstone, *Rigid Body Dynamics Algorithms*, Springer, 2008 (chapters 5-7),
in body coordinates as Pinocchio evaluates them. C(q, v) w, with the Christoffel-consistent
C of Pinocchio's ``computeCoriolisMatrix``, is C w = sum_i J_i^T (I_i Jdot_i w + B(I_i, v_i)
J_i w) with the body Coriolis matrix B(I, v) = (v x* I + (I v) xbar - I v x) / 2 of
S. Echeandia and P. M. Wensing, "Numerical methods to compute the Coriolis matrix and
Christoffel symbols for rigid-body systems", J. Comput. Nonlinear Dynam. 16(9), 2021 (world
coordinates). In body coordinates it is a Newton-Euler pass with two velocities,
v_i = J_i v and w_i = J_i w: with a_i = Jdot_i w (a_i = X_i a_parent + w_i x S_i v_i),
f_i = I_i (a_i + v_i x w_i / 2) + (v_i x* I_i w_i + w_i x* I_i v_i) / 2, tau_i = S_i^T f_i;
bilinear in (v, w), so exactly zero for w = 0.

Conventions are Pinocchio's: a spatial motion is [linear; angular], a spatial force is
[force; moment]; ``model.jointPlacements[j]`` places joint j's frame in its parent's at
q = 0; a joint moves by a rotation about (or a translation along) its axis; body j's
inertia is expressed in joint j's frame. Transforms are applied as a 3x3 rotation and a
3-vector translation on 3-vector halves, and constants that are rounding noise (below
1e-14 from 0 or +-1) are snapped, so SX folds the zeros and ones.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

__all__ = ["PARAMS_PER_BODY", "Structure", "functions", "inertial_params"]

#: Inertial parameters per body: mass, centre of mass (3), rotational inertia (6).
PARAMS_PER_BODY = 10

#: Supported joint kinds: (revolute?, axis index or None for an unaligned axis).
_KINDS: dict[str, tuple[bool, int | None]] = {
    "JointModelRX": (True, 0), "JointModelRY": (True, 1), "JointModelRZ": (True, 2),
    "JointModelRevoluteUnaligned": (True, None),
    "JointModelPX": (False, 0), "JointModelPY": (False, 1), "JointModelPZ": (False, 2),
    "JointModelPrismaticUnaligned": (False, None),
}
_SNAP = 1e-14

Vec = tuple[ca.SX, ca.SX]  # a spatial motion or force: (linear, angular), each SX (3, 1)
Blocks = tuple[ca.SX, ca.SX, ca.SX]  # a spatial inertia [[A, B], [B^T, C]], each SX (3, 3)


def inertial_params(model: pin.Model) -> np.ndarray:
    """The inertial parameters of ``model``'s bodies, the ``p`` input of :class:`Structure`.

    Returns:
        shape (10 * (model.njoints - 1),): for each body j = 1 .. njoints - 1 in order,
        mass [kg], centre of mass cx, cy, cz in joint j's frame [m], and the rotational
        inertia about the centre of mass Ixx, Ixy, Iyy, Ixz, Iyz, Izz [kg m^2].
    """
    out = np.empty(PARAMS_PER_BODY * (model.njoints - 1))
    for j in range(1, model.njoints):
        inert = model.inertias[j]
        i3 = np.asarray(inert.inertia)
        out[PARAMS_PER_BODY * (j - 1):PARAMS_PER_BODY * j] = [
            inert.mass, *np.asarray(inert.lever),
            i3[0, 0], i3[0, 1], i3[1, 1], i3[0, 2], i3[1, 2], i3[2, 2]]
    return out


def _snap(x: np.ndarray) -> np.ndarray:
    y = np.array(x, dtype=float)
    for target in (0.0, 1.0, -1.0):
        y[np.abs(y - target) < _SNAP] = target
    return y


def _skew(x: ca.SX) -> ca.SX:
    return ca.vertcat(ca.horzcat(0, -x[2], x[1]), ca.horzcat(x[2], 0, -x[0]),
                      ca.horzcat(-x[1], x[0], 0))


def _symm(m: ca.SX) -> ca.SX:
    """The symmetric matrix with ``m``'s upper triangle (the lower one is never evaluated)."""
    return ca.densify(ca.triu(m) + ca.triu(m, False).T)


def _mcross(v: Vec, m: Vec) -> Vec:
    """The motion cross product v x m."""
    return ca.cross(v[1], m[0]) + ca.cross(v[0], m[1]), ca.cross(v[1], m[1])


def _fcross(v: Vec, f: Vec) -> Vec:
    """The force cross product v x* f."""
    return ca.cross(v[1], f[0]), ca.cross(v[1], f[1]) + ca.cross(v[0], f[0])


def _add(a: Vec, b: Vec) -> Vec:
    return a[0] + b[0], a[1] + b[1]


def _badd(a: Blocks, b: Blocks) -> Blocks:
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


def _bmul(i: Blocks, v: Vec) -> Vec:
    """A spatial inertia in blocks times a motion."""
    a, b, c = i
    return ca.mtimes(a, v[0]) + ca.mtimes(b, v[1]), ca.mtimes(b.T, v[0]) + ca.mtimes(c, v[1])


class _Body:
    """Body inertia from 10 symbolic parameters: mass m, centre of mass c, inertia Ic."""

    def __init__(self, p: ca.SX) -> None:
        self.m, self.c = p[0], p[1:4]
        self.ic = ca.vertcat(ca.horzcat(p[4], p[5], p[7]), ca.horzcat(p[5], p[6], p[8]),
                             ca.horzcat(p[7], p[8], p[9]))

    def mul(self, v: Vec) -> Vec:
        lin = self.m * (v[0] + ca.cross(v[1], self.c))
        return lin, ca.mtimes(self.ic, v[1]) + ca.cross(self.c, lin)

    def blocks(self) -> Blocks:
        cx = _skew(self.c)
        return (self.m * ca.SX.eye(3), -self.m * cx,
                _symm(self.ic - self.m * ca.mtimes(cx, cx)))


class _Joint:
    """Joint i's numeric structure and, for one q, its transform to/from the parent."""

    def __init__(self, model: pin.Model, j: int, kind: str) -> None:
        self.revolute, self.index = _KINDS[kind]
        self.parent = model.parents[j] - 1
        if self.index is None:
            axis = _snap(np.asarray(model.joints[j].extract().axis, dtype=float).ravel())
            hits = np.flatnonzero(axis)
            if len(hits) == 1 and abs(axis[hits[0]]) == 1.0:
                self.index = int(hits[0])  # an unaligned joint along +-x, y or z
        else:
            axis = np.eye(3)[self.index]
        self.axis = ca.SX(ca.DM(axis))
        placement = model.jointPlacements[j]
        self.r0 = ca.SX(ca.DM(_snap(placement.rotation)))
        self.p0 = ca.SX(ca.DM(_snap(placement.translation)))
        self.move = ca.SX.eye(3)  # at q: the joint's rotation (revolute) or translation

    def at(self, q: ca.SX) -> None:
        """Set the joint position q (SX scalar) used by the transforms below."""
        if self.revolute:
            c, s = ca.cos(q), ca.sin(q)
            rot = s * _skew(self.axis)
            if self.index is None:
                rot += c * ca.SX.eye(3) + (1 - c) * ca.mtimes(self.axis, self.axis.T)
            else:
                for k in range(3):
                    rot[k, k] = 1 if k == self.index else c
            self.move = rot
        else:
            self.move = self.axis * q

    def s(self, x: ca.SX) -> Vec:
        """The joint's motion subspace times x: S x."""
        z = ca.SX.zeros(3, 1)
        return (z, self.axis * x) if self.revolute else (self.axis * x, z)

    def st(self, f: Vec) -> ca.SX:
        """S^T f, the joint's share of a spatial force."""
        return ca.dot(self.axis, f[1] if self.revolute else f[0])

    def motion(self, v: Vec) -> Vec:
        """A motion from the parent's frame to this joint's (Pinocchio's liMi.actInv)."""
        lin = ca.mtimes(self.r0.T, v[0] + ca.cross(v[1], self.p0))
        ang = ca.mtimes(self.r0.T, v[1])
        if self.revolute:
            return ca.mtimes(self.move.T, lin), ca.mtimes(self.move.T, ang)
        return lin + ca.cross(ang, self.move), ang

    def force(self, f: Vec) -> Vec:
        """A force from this joint's frame to the parent's (liMi.act)."""
        lin, ang = f
        if self.revolute:
            lin, ang = ca.mtimes(self.move, lin), ca.mtimes(self.move, ang)
        else:
            ang = ang + ca.cross(self.move, lin)
        lin = ca.mtimes(self.r0, lin)
        return lin, ca.mtimes(self.r0, ang) + ca.cross(self.p0, lin)

    def inertia(self, i: Blocks) -> Blocks:
        """A spatial inertia from this joint's frame to the parent's: X^T I X."""
        i = _rotate(self.move, i) if self.revolute else _translate(self.move, i)
        return _translate(self.p0, _rotate(self.r0, i))


def _rotate(r: ca.SX, i: Blocks) -> Blocks:
    a, b, c = i
    return (_symm(ca.mtimes(ca.mtimes(r, a), r.T)), ca.mtimes(ca.mtimes(r, b), r.T),
            _symm(ca.mtimes(ca.mtimes(r, c), r.T)))


def _translate(t: ca.SX, i: Blocks) -> Blocks:
    a, b, c = i
    px = _skew(t)
    ap, pb = ca.mtimes(a, px), ca.mtimes(px, b)
    return a, b - ap, _symm(c + pb + pb.T - ca.mtimes(px, ap))


class Structure:
    """The kinematic structure of a Pinocchio model, for symbolic dynamics.

    Every method takes SX column vectors of length ``n``: joint positions q [rad or m],
    velocities v, w [rad/s or m/s], accelerations a [rad/s^2 or m/s^2], torques tau
    [N m or N], and ``p``, the SX inertial parameters (length 10 n, ordered as
    :func:`inertial_params`); each returns an SX expression.

    Args:
        model: a model whose joints are all RX, RY, RZ, RevoluteUnaligned, PX, PY, PZ or
            PrismaticUnaligned, with zero armature.

    Raises:
        ValueError: an unsupported joint kind (the message names it), nq != nv, or a
            nonzero ``model.armature``.
    """

    def __init__(self, model: pin.Model) -> None:
        for j in range(1, model.njoints):
            kind = model.joints[j].shortname()
            if kind not in _KINDS:
                raise ValueError(
                    f"joint {model.names[j]!r} is a {kind}; symbolic dynamics support only "
                    f"{', '.join(_KINDS)}")
        if model.nq != model.nv:
            raise ValueError(f"symbolic dynamics need nq == nv, got {model.nq} != {model.nv}")
        if np.any(np.asarray(model.armature) != 0):
            raise ValueError("symbolic dynamics need zero armature, got "
                             f"{np.asarray(model.armature).tolist()}")
        self.n: int = model.nv
        self._joints = [_Joint(model, j, model.joints[j].shortname())
                        for j in range(1, model.njoints)]
        g = ca.SX(ca.DM(np.asarray(model.gravity.linear, dtype=float)))
        self._a0: Vec = (-g, ca.SX.zeros(3, 1))  # the base accelerates against gravity

    def _setup(self, q: ca.SX, p: ca.SX) -> list[_Body]:
        if q.numel() != self.n or p.numel() != PARAMS_PER_BODY * self.n:
            raise ValueError(f"need q of length {self.n} and p of length "
                             f"{PARAMS_PER_BODY * self.n}, got {q.numel()} and {p.numel()}")
        for i, jt in enumerate(self._joints):
            jt.at(q[i])
        return [_Body(p[PARAMS_PER_BODY * i:PARAMS_PER_BODY * (i + 1)])
                for i in range(self.n)]

    def _velocities(self, v: ca.SX) -> list[Vec]:
        out: list[Vec] = []
        for i, jt in enumerate(self._joints):
            vj = jt.s(v[i])
            out.append(vj if jt.parent < 0 else _add(jt.motion(out[jt.parent]), vj))
        return out

    def _backward(self, f: list[Vec]) -> ca.SX:
        tau = [ca.SX(0)] * self.n
        for i in reversed(range(self.n)):
            jt = self._joints[i]
            tau[i] = jt.st(f[i])
            if jt.parent >= 0:
                f[jt.parent] = _add(f[jt.parent], jt.force(f[i]))
        return ca.vertcat(*tau)

    def rnea(self, q: ca.SX, v: ca.SX, a: ca.SX, p: ca.SX) -> ca.SX:
        """Inverse dynamics tau = M(q) a + C(q, v) v + G(q) (RNEA).

        Args:
            q, v, a: positions, velocities, accelerations, each SX (n, 1).
            p: inertial parameters, SX (10 n, 1).

        Returns:
            tau, SX (n, 1) [N m or N]; as ``pin.rnea(model, data, q, v, a)``.
        """
        bodies = self._setup(q, p)
        vel = self._velocities(v)
        acc: list[Vec] = []
        f: list[Vec] = []
        for i, jt in enumerate(self._joints):
            base = self._a0 if jt.parent < 0 else acc[jt.parent]
            ai = _add(_add(jt.motion(base), jt.s(a[i])), _mcross(vel[i], jt.s(v[i])))
            acc.append(ai)
            f.append(_add(bodies[i].mul(ai), _fcross(vel[i], bodies[i].mul(vel[i]))))
        return self._backward(f)

    def gravity(self, q: ca.SX, p: ca.SX) -> ca.SX:
        """The generalized gravity G(q) = rnea(q, 0, 0, p), SX (n, 1) [N m or N]."""
        z = ca.SX.zeros(self.n, 1)
        return self.rnea(q, z, z, p)

    def coriolis_times(self, q: ca.SX, v: ca.SX, w: ca.SX, p: ca.SX) -> ca.SX:
        """C(q, v) w with Pinocchio's (Christoffel-consistent) Coriolis matrix C.

        Args:
            q: positions, SX (n, 1).
            v: the velocities C depends on, SX (n, 1).
            w: the vector C multiplies, SX (n, 1) [rad/s or m/s].
            p: inertial parameters, SX (10 n, 1).

        Returns:
            SX (n, 1) [N m or N], as ``pin.computeCoriolisMatrix(model, data, q, v) @ w``;
            bilinear in (v, w), exactly zero for w = 0, and C(q, v) v = rnea(q, v, 0) - G.
        """
        bodies = self._setup(q, p)
        vel, wel = self._velocities(v), self._velocities(w)
        acc: list[Vec] = []
        f: list[Vec] = []
        for i, jt in enumerate(self._joints):
            ai = _mcross(wel[i], jt.s(v[i]))  # Jdot_i w
            if jt.parent >= 0:
                ai = _add(jt.motion(acc[jt.parent]), ai)
            acc.append(ai)
            body, vi, wi = bodies[i], vel[i], wel[i]
            half = _mcross(vi, wi)
            fl, fa = body.mul((ai[0] + 0.5 * half[0], ai[1] + 0.5 * half[1]))
            lin, ang = _add(_fcross(vi, body.mul(wi)), _fcross(wi, body.mul(vi)))
            f.append((fl + 0.5 * lin, fa + 0.5 * ang))
        return self._backward(f)

    def mass_matrix(self, q: ca.SX, p: ca.SX) -> ca.SX:
        """The mass matrix M(q) (composite rigid-body algorithm), SX (n, n).

        Exactly symmetric [kg m^2, kg m or kg]; as ``pin.crba(model, data, q)`` symmetrised.
        """
        bodies = self._setup(q, p)
        comp = [b.blocks() for b in bodies]
        m = ca.SX.zeros(self.n, self.n)
        for i in reversed(range(self.n)):
            jt = self._joints[i]
            f = _bmul(comp[i], jt.s(ca.SX(1)))
            m[i, i] = jt.st(f)
            k = i
            while self._joints[k].parent >= 0:
                f = self._joints[k].force(f)
                k = self._joints[k].parent
                m[k, i] = m[i, k] = self._joints[k].st(f)
            if jt.parent >= 0:
                comp[jt.parent] = _badd(comp[jt.parent], jt.inertia(comp[i]))
        return m

    def aba(self, q: ca.SX, v: ca.SX, tau: ca.SX, p: ca.SX) -> ca.SX:
        """Forward dynamics a = M(q)^-1 (tau - C(q, v) v - G(q)), articulated-body, O(n).

        Args:
            q, v: positions and velocities, SX (n, 1).
            tau: joint torques or forces, SX (n, 1) [N m or N].
            p: inertial parameters, SX (10 n, 1).

        Returns:
            a, SX (n, 1) [rad/s^2 or m/s^2], as ``pin.aba(model, data, q, v, tau)``.
        """
        return self._aba(q, v, tau, p, self._a0)

    def solve_mass(self, q: ca.SX, x: ca.SX, p: ca.SX) -> ca.SX:
        """M(q)^-1 x, SX (n, 1) [rad/s^2 or m/s^2], for x SX (n, 1) [N m or N].

        The articulated-body algorithm with zero velocity and no gravity.
        """
        return self._aba(q, ca.SX.zeros(self.n, 1), x, p, (ca.SX.zeros(3, 1),) * 2)

    def _aba(self, q: ca.SX, v: ca.SX, tau: ca.SX, p: ca.SX, a0: Vec) -> ca.SX:
        bodies = self._setup(q, p)
        vel = self._velocities(v)
        n, joints = self.n, self._joints
        bias = [_mcross(vel[i], joints[i].s(v[i])) for i in range(n)]
        art = [b.blocks() for b in bodies]
        pa = [_fcross(vel[i], bodies[i].mul(vel[i])) for i in range(n)]
        us: list[Vec] = [(ca.SX(), ca.SX())] * n
        dinv, uu = [ca.SX(0)] * n, [ca.SX(0)] * n
        for i in reversed(range(n)):
            jt = joints[i]
            big_a, big_b, big_c = art[i]
            if jt.revolute:
                u = (ca.mtimes(big_b, jt.axis), ca.mtimes(big_c, jt.axis))
            else:
                u = (ca.mtimes(big_a, jt.axis), ca.mtimes(big_b.T, jt.axis))
            us[i] = u
            dinv[i] = 1 / jt.st(u)
            uu[i] = tau[i] - jt.st(pa[i])
            if jt.parent < 0:
                continue
            ul, ua = u[0] * dinv[i], u[1] * dinv[i]
            ia = (_symm(big_a - ca.mtimes(ul, u[0].T)), big_b - ca.mtimes(ul, u[1].T),
                  _symm(big_c - ca.mtimes(ua, u[1].T)))
            pai = _add(_add(pa[i], _bmul(ia, bias[i])), (ul * uu[i], ua * uu[i]))
            art[jt.parent] = _badd(art[jt.parent], jt.inertia(ia))
            pa[jt.parent] = _add(pa[jt.parent], jt.force(pai))
        acc: list[Vec] = []
        qdd = [ca.SX(0)] * n
        for i, jt in enumerate(joints):
            ai = _add(jt.motion(a0 if jt.parent < 0 else acc[jt.parent]), bias[i])
            ui = us[i]
            qdd[i] = (uu[i] - ca.dot(ui[0], ai[0]) - ca.dot(ui[1], ai[1])) * dinv[i]
            acc.append(_add(ai, jt.s(qdd[i])))
        return ca.vertcat(*qdd)


def functions(model: pin.Model) -> dict[str, ca.Function]:
    """CasADi Functions of ``model``'s symbolic dynamics, callable with numbers.

    Returns:
        "rnea" (q, v, a, p), "aba" (q, v, tau, p), "gravity" (q, p),
        "coriolis_times" (q, v, w, p), "mass_matrix" (q, p) and "solve_mass" (q, x, p);
        vectors of length n = model.nv, p of length 10 n (:func:`inertial_params`).
    """
    s = Structure(model)
    q, v, a = (ca.SX.sym(name, s.n) for name in ("q", "v", "a"))
    p = ca.SX.sym("p", PARAMS_PER_BODY * s.n)
    return {
        "rnea": ca.Function("rnea", [q, v, a, p], [s.rnea(q, v, a, p)]),
        "aba": ca.Function("aba", [q, v, a, p], [s.aba(q, v, a, p)]),
        "gravity": ca.Function("gravity", [q, p], [s.gravity(q, p)]),
        "coriolis_times": ca.Function("coriolis_times", [q, v, a, p],
                                      [s.coriolis_times(q, v, a, p)]),
        "mass_matrix": ca.Function("mass_matrix", [q, p], [s.mass_matrix(q, p)]),
        "solve_mass": ca.Function("solve_mass", [q, a, p], [s.solve_mass(q, a, p)]),
    }
