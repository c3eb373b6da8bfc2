"""Different plants in one batch, exactly: a forest of stacked Pinocchio models.

The simulator advances ``B`` runs in lock-step, and Pinocchio's batched ABA
(``abaInParallel`` over a ``ModelPool``) evaluates *one* model on ``B`` states: a pool holds
copies of one model, one per thread, not one model per state. A Monte-Carlo sweep wants a
different plant per run. :class:`PlantBatch` does that exactly: it stacks the plant models
side by side as the trees of a *forest* model (every copy's first joint hangs from the
universe), whose configuration is the concatenation of the runs' states. The trees share
no body, so ABA on the forest is ABA on each tree with the same floating-point operations:
with ``pin.Convention.WORLD`` (the one ``abaInParallel`` uses; ``pin.aba``'s default,
``LOCAL``, differs by about 1e-12) the accelerations are bitwise equal to the simulator's
own plant step on each model alone, and so are whole simulations (tested). The cost per
run is about the same-model batch's (0.9 µs against 0.7 µs of ABA per thesis arm). A forest
holds at most :attr:`PlantBatch.GROUP` trees, because Pinocchio's ``createData`` grows much
faster than linearly with the number of joints. The simulator hands the plant step ``(n,
B)`` transposes of C-ordered ``(B, n)`` arrays, whose memory already is the forests'
configuration vectors, so nothing is copied on the way in. Friction with per-run
coefficients is applied inside the plant step (the simulator's arithmetic); the
controller stays one batched controller on the nominal model.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError
from ..util.arrays import as_real
from .perturbations import Friction, subtract_friction
from .plant import FrictionRows

__all__ = ["MAX_PLANTS", "PlantBatch", "check_plants", "stack_models"]

#: Most plants in one batch: each forest of :attr:`PlantBatch.GROUP` plants holds its own
#: model and data (about 0.1 MB per plant for the thesis arm, 0.6 MB for UR5).
MAX_PLANTS = 2_000


def check_plants(count: int, what: str) -> None:
    """Refuse a batch of more than :data:`MAX_PLANTS` plant models (``what`` says whose).

    Raises:
        ConfigError: too many; the message says the bound.
    """
    if count > MAX_PLANTS:
        shown = f"{count}" if count < 10**9 else f"{count:.3g}"
        raise ConfigError(f"{what} is {shown} plant models in one batch; at most "
                          f"{MAX_PLANTS}")


def stack_models(models: Sequence[pin.Model]) -> pin.Model:
    """One forest model whose trees are ``models`` (same joint layout, ``nq == nv``).

    Joint ``j`` of tree ``k`` is joint ``k·(njoints − 1) + j`` of the forest and its
    velocity index is ``k·nv + idx_v``. Inertias are copied as they are (not re-added,
    which would round the centre of mass), so ABA on the forest is bitwise ABA on each
    model.

    Raises:
        ConfigError: no models, models of different layouts, or ``nq != nv``.
    """
    _check_layout(models)
    first = models[0]
    out = pin.Model()
    out.name = f"{first.name}x{len(models)}"
    out.gravity = first.gravity
    armature = []
    for k, mk in enumerate(models):
        offset = out.njoints - 1
        for j in range(1, mk.njoints):
            jm = mk.joints[j]
            parent = mk.parents[j]
            v = slice(jm.idx_v, jm.idx_v + jm.nv)
            jid = out.addJoint(
                0 if parent == 0 else offset + parent, jm.extract(), mk.jointPlacements[j],
                f"{k}/{mk.names[j]}", mk.effortLimit[v], mk.velocityLimit[v],
                mk.lowerPositionLimit[jm.idx_q: jm.idx_q + jm.nq],
                mk.upperPositionLimit[jm.idx_q: jm.idx_q + jm.nq],
            )
            out.inertias[jid] = mk.inertias[j]
        armature.append(np.asarray(mk.armature, dtype=float))
    out.armature = np.concatenate(armature)
    return out


def _check_layout(models: Sequence[pin.Model]) -> None:
    """What :func:`stack_models` refuses: no models, ``nq != nv``, or a model whose joint
    layout (kinds, parents, nv) is not model 0's.

    Raises:
        ConfigError: the message names the model.
    """
    if not models:
        raise ConfigError("stack_models needs at least one model")
    first = models[0]
    kinds = [first.joints[j].shortname() for j in range(1, first.njoints)]
    if first.nq != first.nv:
        raise ConfigError("stacked plants need nq == nv (revolute/prismatic joints)")
    parents = list(first.parents)
    for k, mk in enumerate(models):
        if ([mk.joints[j].shortname() for j in range(1, mk.njoints)] != kinds
                or mk.nv != first.nv or list(mk.parents) != parents):
            raise ConfigError(f"plant model {k} does not have the joint layout of model 0")


class PlantBatch:
    """``B`` different plants simulated as one batch (a :class:`~arm3dof.model.plant.Plant`
    for :func:`~arm3dof.simulate.simulate`).

    Args:
        models: one plant model per run (same joint layout, ``nq == nv``).
        frictions: one friction per run (or None for none), all of the same law and
            ``eps``; or None (no friction). Pass ``friction=None`` to ``simulate``: the
            plant step applies these.

    The native closed loop reads ``models`` and the per-run friction
    (:attr:`run_friction`) and compiles the arm once with the inertias as per-run inputs.
    """

    #: plants per forest model: Pinocchio's ``createData`` grows much faster than
    #: linearly with the number of joints (0.8 ms for 8 thesis arms, 25 ms for 32, 9 s for
    #: 128), while ABA costs the same per tree from about 4 trees on.
    GROUP = 8

    def __init__(self, models: Sequence[pin.Model],
                 frictions: Sequence[Friction | None] | None = None) -> None:
        self.models = list(models)
        self.batch = len(self.models)
        if self.batch == 0:
            raise ConfigError("a plant batch needs at least one plant model")
        check_plants(self.batch, f"a batch of {self.batch} plants")
        _check_layout(self.models)  # refused here; the forests are made on first use
        self._forests: list[tuple[int, int, pin.Model, pin.Data]] | None = None
        self.nq = self.nv = int(self.models[0].nv)
        self.threads = 1
        self._fv = self._fs = None
        self._smooth, self._eps = False, 1.0
        if frictions is not None:
            if len(frictions) != self.batch:
                raise ConfigError(f"{len(frictions)} frictions for {self.batch} plants")
            active = [f for f in frictions if f is not None and f.active]
            if active:
                laws = {(f.law, f.eps) for f in active}
                if len(laws) > 1:
                    raise ConfigError(f"the plants' frictions must share law and eps, got {laws}")
                n = self.nv
                self._fv = np.zeros((self.batch, n))
                self._fs = np.zeros((self.batch, n))
                for b, f in enumerate(frictions):
                    if f is not None and f.active:
                        self._fv[b] = np.broadcast_to(np.asarray(f.viscous, dtype=float), (n,))
                        self._fs[b] = np.broadcast_to(np.asarray(f.coulomb, dtype=float), (n,))
                law, eps = laws.pop()
                self._smooth, self._eps = law == "smooth", float(eps)

    @property
    def forests(self) -> list[tuple[int, int, pin.Model, pin.Data]]:
        """``(first run, last run + 1, forest model, its data)`` per :attr:`GROUP` plants,
        made on first use: the NumPy path's plant step needs them, the native loop reads
        :attr:`models` (stacking and ``createData`` were a tenth of a sweep's time)."""
        if self._forests is None:
            forests = []
            for start in range(0, self.batch, self.GROUP):
                stop = min(self.batch, start + self.GROUP)
                forest = stack_models(self.models[start:stop])
                forests.append((start, stop, forest, forest.createData()))
            self._forests = forests
        return self._forests

    def threads_for(self, batch: int) -> int:
        return 1

    @property
    def run_friction(self) -> FrictionRows | None:
        """The per-run friction this plant applies (a
        :class:`~arm3dof.model.plant.RunFriction`), or None."""
        if self._fv is None or self._fs is None:
            return None
        return FrictionRows(self._fv, self._fs, self._smooth, self._eps)

    def _check(self, batch: int) -> None:
        if batch != self.batch:
            raise ConfigError(f"this plant batch has {self.batch} plants, the controller "
                              f"drives {batch} runs")

    def aba_kernel(self, batch: int):
        """Forward dynamics for the simulator's hot loop (see :meth:`Dynamics.aba_kernel`)."""
        self._check(batch)  # at once; the forests only when the kernel first runs (the
        # simulator asks for a kernel on either path and the native loop never calls it)
        aba, n, world = pin.aba, self.nv, pin.Convention.WORLD
        fv, fs, smooth, eps = self._fv, self._fs, self._smooth, self._eps
        tau = np.empty((batch, self.nv))
        fbuf = np.empty((batch, self.nv))

        def kernel(q_t: np.ndarray, v_t: np.ndarray, tau_t: np.ndarray,
                   out_t: np.ndarray) -> None:
            q, v, u = q_t.T, v_t.T, tau_t.T  # C-ordered (B, n): the forest's vectors
            if fs is None or fv is None:
                t = u
            else:  # the simulator's friction kernel, with per-run coefficients
                t = subtract_friction(u, v, fv, fs, smooth, eps, tau, fbuf)
            qf, vf, tf = q.reshape(-1), v.reshape(-1), t.reshape(-1)
            out = out_t.T
            for start, stop, model, data in self.forests:
                i, j = start * n, stop * n
                out[start:stop] = aba(model, data, qf[i:j], vf[i:j], tf[i:j],
                                       world).reshape(-1, n)

        return kernel

    def aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics of every plant at its own state (friction included), (B, nv)."""
        rows = []
        for x, what in ((q, "q"), (v, "v"), (tau, "tau")):
            arr = as_real(x, what)
            if arr.ndim not in (1, 2) or arr.shape[-1] != self.nv or (
                    arr.ndim == 2 and arr.shape[0] not in (1, self.batch)):
                raise ConfigError(f"{what} must have shape ({self.batch}, {self.nv}) or "
                                  f"({self.nv},), got {arr.shape}")
            rows.append(np.ascontiguousarray(np.broadcast_to(arr, (self.batch, self.nv))))
        out = np.empty((self.batch, self.nv))
        self.aba_kernel(self.batch)(rows[0].T, rows[1].T, rows[2].T, out.T)
        return out
