"""The controller interface: a law (:meth:`Controller.control` and its state) and what it
declares as data — its gain schema (:mod:`.schema`), the options it takes (:mod:`.options`),
its theory hooks (:mod:`.theory`) — from which the CLI, tuning, sweeps, reports, certify and
the native loop are built, so a new law is one file (docs/controllers.md).

An instance is evaluated at the control instants on a batch of ``B`` states and returns the
torque to hold over the next control period. The thesis's laws share the model
feed-forward ``u_ff = M(θ) θ̈r + C(θ, θ̇) θ̇r + G(θ)``, computed from the *controller's*
model (which may differ from the plant's) with one RNEA call, plus two more (RNEA
polarisation, see :mod:`arm3dof.model.dynamics`) when the reference moves.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import fields
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np

from ..exceptions import InvalidGains
from .declare import complete
from .design import SLOW_RATE, Design
from .ops import NumpyOps, Ops
from .options import OPTIONS, ControllerOptions, select_options
from .plugin import is_builtin, plugin_call
from .schema import GainSchema
from .theory import Theory, switching_df

if TYPE_CHECKING:  # annotations only: the controllers load without Pinocchio
    from ..model.dynamics import Dynamics

__all__ = ["OPTIONS", "SLOW_RATE", "Controller", "Design", "GainArray", "switch"]

GainArray = float | list[float] | np.ndarray
Switching = Literal["sign", "tanh", "sat"]


def switch(s: Any, kind: Switching, eps: float, ops: Ops | None = None) -> Any:
    """The switching function: ``sign(s)``, ``tanh(s/eps)`` or ``clip(s/eps, −1, 1)``
    (with ``ops``'s functions, NumPy's by default)."""
    xp: Any = np if ops is None else ops
    if kind == "tanh":
        return xp.tanh(s / eps)
    if kind == "sign":
        return xp.sign(s)
    return xp.clip(s / eps, -1.0, 1.0)


class Controller(ABC):
    """A batched joint-space control law and what it declares (class attributes).

    Args:
        model: dynamics of the controller's model (used for the feed-forward).
        gains: gain name -> scalar (all joints), ``(n,)`` (per joint) or ``(B, n)`` (one row
            per run of the batch), as its :attr:`schema` says.
        **options: the :class:`~arm3dof.controllers.options.ControllerOptions` it takes
            (``law``, ``switching``, ``eps``, ``torque_limit``, ``anti_windup``), each then
            an attribute of the instance (``eps`` None: :attr:`default_eps`; torque limits
            as an ``(n,)`` array or None).

    Raises:
        InvalidGains: a gain is missing, unknown, of the wrong shape, non-finite or negative
            (the message names the gain and the joint), or an option the law does not take.

    A law declares ``schema`` (a :class:`~.schema.GainSchema`) or the shorter
    ``gain_names`` (with ``gain_doc``, ``strictly_positive``), and ``theory`` (a
    :class:`~.theory.Theory`) or ``twisting_gains``/``reaching_gain``/``has_surface``;
    either form is completed from the other when the class is defined.
    """

    #: registry name: a lower-case identifier (``--controller NAME``)
    name: ClassVar[str]
    #: how tables, legends and reports show it (default: the name in capitals)
    label: ClassVar[str] = ""
    #: one line for ``arm3dof controllers`` and the CLI's help
    summary: ClassVar[str] = ""
    #: its gains: names in vector order, units, sign rules, tuning vector and bounds
    schema: ClassVar[GainSchema]
    #: what the theory knows of it: surface, checked gains, describing function
    theory: ClassVar[Theory] = Theory()
    #: the options (fields of ControllerOptions) this law takes
    options: ClassVar[frozenset[str]] = frozenset({"torque_limit", "anti_windup"})
    #: boundary layer of tanh/sat when ``eps`` is not given [rad/s]
    default_eps: ClassVar[float] = 1.0
    #: the torque weight ``w`` of the cost J (4.25), and PSO iterations of a tuning run
    cost_weight: ClassVar[float] = 0.05
    iterations: ClassVar[int] = 40
    #: a fixed plot colour, or None (one is handed out); where it was loaded from
    color: ClassVar[str | None] = None
    source: ClassVar[str] = ""
    #: names of the law's internal state (integrals, adapted gains), each (n,) per run
    state_names: ClassVar[tuple[str, ...]] = ()
    # read-only views of schema and theory (a plug-in may declare these instead)
    gain_names: ClassVar[tuple[str, ...]]
    gain_doc: ClassVar[dict[str, str]] = {}
    strictly_positive: ClassVar[frozenset[str]] = frozenset()
    twisting_gains: ClassVar[tuple[str, str] | None] = None
    reaching_gain: ClassVar[str | None] = None
    has_surface: ClassVar[bool] = False

    def __init_subclass__(cls, **kw: Any) -> None:
        """Complete the declaration (:func:`~.declare.complete`)."""
        super().__init_subclass__(**kw)
        complete(cls)

    @classmethod
    def display_name(cls) -> str:
        """The label shown in tables and plots."""
        return cls.label or cls.name.upper()

    @classmethod
    @abstractmethod
    def default_gains(cls, design: Design) -> dict[str, np.ndarray]:
        """Gains for any arm, per joint (each ``(n,)``), from ``design`` (mass matrix, h)."""

    @classmethod
    def default_caveat(cls, design: Design) -> str | None:
        """Why the default gains may not settle the arm of ``design``, or None.

        Taken here to be diagonal gains: caveated where the arm's slowest mode under them
        decays slower than :data:`SLOW_RATE` at the control period
        (:meth:`Design.slowest_rate`), as at a configuration where two joint axes line up.
        A law overrides it (STSMC's is stricter; computed torque has none).
        """
        return design.diagonal_caveat()

    @classmethod
    def default_bounds(cls, design: Design,
                       per_joint: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """PSO bounds: the schema's ``bound_factors ×`` :meth:`default_gains`."""
        return cls.schema.bounds(cls.default_gains(design), design.n, per_joint)

    @classmethod
    def select_options(cls, options: Mapping[str, Any]) -> dict[str, Any]:
        """The entries of ``options`` this law takes, without the unset (None) ones."""
        return select_options(cls.options, options)

    # -- an instance ----------------------------------------------------------------------
    def __init__(self, model: Dynamics, gains: Mapping[str, GainArray], **options: Any) -> None:
        self.model = model
        self.n = model.nv
        opts = ControllerOptions.build(self.name, self.options, options)
        arrays = self.schema.check_table(self.name, gains, self.n)
        self.batch = max((a.shape[0] for a in arrays.values()), default=1)
        for g, a in arrays.items():
            if a.shape[0] not in (1, self.batch):
                raise InvalidGains(
                    f"{self.name}: gain {g!r} has {a.shape[0]} rows, others have {self.batch}")
        self.gains = {g: np.ascontiguousarray(np.broadcast_to(a, (self.batch, self.n)))
                      for g, a in arrays.items()}
        opts.check()
        for f in fields(opts):  # each option an attribute the law reads
            setattr(self, f.name, getattr(opts, f.name))
        self.law, self.switching = opts.law, opts.switching
        self.anti_windup = bool(opts.anti_windup)
        self.eps = float(self.default_eps if opts.eps is None else opts.eps)
        if not self.eps > 0:
            raise InvalidGains(f"eps must be > 0, got {self.eps}")
        self.torque_limit: np.ndarray | None = None
        if opts.torque_limit is not None:
            lim = np.broadcast_to(np.asarray(opts.torque_limit, dtype=float), (self.n,)).copy()
            if not np.all(lim > 0):
                raise InvalidGains(f"torque limits must be > 0 N·m, got {lim.tolist()}")
            self.torque_limit = lim
        self.h = 0.01
        self.wrap: np.ndarray | None = None
        self.ops: Ops = NumpyOps(model, self.batch)
        self.state: dict[str, np.ndarray] = {}

    # -- the gain vector (tuning) ---------------------------------------------------------
    @classmethod
    def vector_layout(cls, n: int, per_joint: bool = False) -> list[tuple[str, int]]:
        """How a flat gain vector (PSO's particle) maps to gains: ``[(name, size), ...]``."""
        return cls.schema.vector_layout(n, per_joint)

    @classmethod
    def vector_size(cls, n: int, per_joint: bool = False) -> int:
        return sum(size for _, size in cls.vector_layout(n, per_joint))

    @classmethod
    def gains_from_vector(cls, x: np.ndarray, n: int,
                          per_joint: bool = False) -> dict[str, np.ndarray]:
        """Split flat vectors ``(B, p)`` or ``(p,)`` into gains of shape ``(B, size)``."""
        return cls.schema.from_vector(cls.name, x, n, per_joint)

    def gains_as_vector(self, per_joint: bool = False) -> np.ndarray:
        """The gains as flat vectors, shape (B, p) (inverse of :meth:`gains_from_vector`)."""
        parts = [self.gains[g][:, :size] for g, size in self.vector_layout(self.n, per_joint)]
        return np.concatenate(parts, axis=1)

    # -- evaluation ----------------------------------------------------------------------
    @classmethod
    def native_law(cls) -> bool:
        """Whether the law is written as :meth:`control` (and so runs in the native loop)."""
        return cls.control is not Controller.control

    def initial_state(self) -> dict[str, np.ndarray]:
        """The internal state at the start of a run, each (B, n): zeros unless a law says."""
        return {name: np.zeros((self.batch, self.n)) for name in self.state_names}

    def reset(self, h: float, wrap: np.ndarray | None = None) -> None:
        """Clear the internal state (integrals) before a run with control period ``h`` [s].

        ``wrap`` marks joints (continuous ones) whose position error wraps to [−π, π).
        """
        self.h = float(h)
        self.wrap = None if wrap is None or not np.any(wrap) else np.asarray(wrap, dtype=bool)
        self.state = self.initial_state()

    def error(self, q: Any, q_ref: Any, ops: Ops | None = None) -> Any:
        """Position error ``e = q − q_ref`` [rad], wrapped to [−π, π) on continuous joints."""
        return (ops or self.ops).wrapped(q - q_ref, self.wrap)

    def feedforward(self, ops: Ops, g: Mapping[str, Any], q: Any, v: Any, v_ref: Any,
                    a_ref: Any) -> Any:
        """``M(q) a + C(q, v) θ̇r + G(q)`` [N·m] with ``a = θ̈r`` (thesis law) or
        ``θ̈r − c∘ė`` (``full``, ``c`` the surface gain its theory declares), from the
        controller's model; ``g`` the gains."""
        surface = self.theory.surface
        acc = a_ref if self.law != "full" or surface is None else a_ref - g[surface] * (
            v - v_ref)  # a law takes "full" only with a surface (the registry checks)
        return ops.rnea(q, ops.zeros(), acc) + ops.coriolis_times(q, v, v_ref)

    def saturate(self, u: Any, ops: Ops | None = None) -> Any:
        """``u`` within the torque limits, if any."""
        if self.torque_limit is None:
            return u
        ops = ops or self.ops
        lim = ops.const(self.torque_limit)
        return ops.clip(u, -lim, lim)

    def winding_up(self, u: Any, d_integral: Any, ops: Ops | None = None) -> Any:
        """Anti-windup by conditional integration (clamping): a (B, n) condition, or None.

        True where the unsaturated torque ``u`` is beyond its limit and this step's change of
        the integral term's torque ``d_integral`` pushes it further out: the integrator
        update is then skipped for that run and joint. None without torque limits (or
        without anti-windup).
        """
        if self.torque_limit is None or not self.anti_windup:
            return None
        ops = ops or self.ops
        beyond = ops.abs(u) > ops.const(self.torque_limit)
        return ops.logical_and(beyond, ops.sign(d_integral) == ops.sign(u))

    def control(self, ops: Ops, g: Mapping[str, Any], state: Mapping[str, Any], q: Any,
                v: Any, q_ref: Any, v_ref: Any, a_ref: Any,
                ) -> tuple[Any, Any, dict[str, Any]]:
        """The law, once for the NumPy and the native path (:mod:`arm3dof.controllers.ops`).

        Args:
            ops: the array namespace to compute with.
            g: the gains by name. state: the internal state by name (:attr:`state_names`).
            q, v: the measured state [rad, rad/s]. q_ref, v_ref, a_ref: the reference.

        Returns:
            ``(u, s, state)``: the torque [N·m] (saturated), the sliding variable (or None
            for a law without one) and the state after this sample.
        """
        raise NotImplementedError(f"{self.name} implements compute(), not control()")

    def compute(
        self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray,
        a_ref: np.ndarray, moving: bool,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Torque ``u`` [N·m] (B, n) at state ``q, v`` and the sliding variable (or None).

        Called once per control period, in time order, after :meth:`reset`. A law written as
        :meth:`control` gets this; one written directly here runs on the NumPy path only. A
        plug-in's law that raises or returns something else than ``(u, s, state)`` of the
        right shapes is one :class:`ConfigError` naming its file and class.
        """
        if is_builtin(type(self)):
            u, s, self.state = self.control(self.ops, self.gains, self.state, q, v, q_ref,
                                            v_ref, a_ref)
            return u, s
        return plugin_call(self, q, v, q_ref, v_ref, a_ref)

    def theory_gains(self) -> dict[str, np.ndarray]:
        """The current values of the gains the theory checks (:attr:`Theory.checked`),
        each (B, n): the gains themselves unless the law adapts them."""
        return {g: self.gains[g] for g in self.theory.checked}

    def switching_df(self, amplitude: float, root: bool = False) -> float:
        """The describing function of ``sw(s)`` (or, with ``root``, of ``|s|^½ sw(s)``) at
        ``amplitude`` [rad/s], for this law's switching and eps (:func:`.theory.switching_df`)."""
        return switching_df(switch, self.switching, self.eps, float(amplitude), bool(root))

    def harmonic_gain(self, joint: int, amplitude: float, omega: float) -> complex | None:
        """The law's describing function at ``joint``: the first-harmonic gain from
        ``s = A sin ωt`` (``amplitude`` [rad/s], ``omega`` [rad/s]) to ``−u`` about the
        feed-forward [N·m/(rad/s)], from the terms its :attr:`theory` declares (None: none),
        for the limit-cycle prediction of :mod:`arm3dof.theory.describing`."""
        return self.theory.harmonic(self.gains, joint, amplitude, omega, self.switching_df)

