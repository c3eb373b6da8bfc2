"""The controller interface: the spec every command reads, gain validation, switching.

A controller class carries everything a command needs to know about it (its *spec*): its
name and label, gain names with units and sign rules, which options apply (law,
switching, eps, torque limit, anti-windup), the thesis's presets where they exist (gains,
PSO bounds, reported step figures), default gains for any arm derived from the mass
matrix (:meth:`Controller.default_gains` from a :class:`Design`), PSO bounds and
iterations, and the torque weight ``w`` of the cost J (4.25). The CLI's choices and help,
tuning, sweeps and reports are built from it, so a new law is one file.

An instance is evaluated at the control instants on a batch of ``B`` states and returns the
torque to hold over the next control period. The thesis's laws share the model
feed-forward ``u_ff = M(θ) θ̈r + C(θ, θ̇) θ̇r + G(θ)``, computed from the *controller's*
model (which may differ from the plant's) with one RNEA call, plus two more (RNEA
polarisation, see :mod:`arm3dof.model.dynamics`) when the reference moves.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np

from ..exceptions import ConfigError, InvalidGains
from .ops import NumpyOps, Ops

if TYPE_CHECKING:  # annotations only: the controllers load without Pinocchio
    from ..model.dynamics import Dynamics

__all__ = ["OPTIONS", "SLOW_RATE", "Controller", "Design", "GainArray", "switch"]

GainArray = float | list[float] | np.ndarray
Switching = Literal["sign", "tanh", "sat"]
SWITCHING = ("sign", "tanh", "sat")
#: The slowest decay rate [1/s] below which diagonal default gains are warned about: a
#: 2 % settling from a step takes about 4 / rate, 8 s at 0.5/s.
SLOW_RATE = 0.5
#: The controller options a command may set; each class says which of them it takes.
OPTIONS = ("law", "switching", "eps", "torque_limit", "anti_windup")


def switch(s: Any, kind: Switching, eps: float, ops: Ops | None = None) -> Any:
    """The switching function: ``sign(s)``, ``tanh(s/eps)`` or ``clip(s/eps, −1, 1)``
    (with ``ops``'s functions, NumPy's by default)."""
    xp: Any = np if ops is None else ops
    if kind == "tanh":
        return xp.tanh(s / eps)
    if kind == "sign":
        return xp.sign(s)
    return xp.clip(s / eps, -1.0, 1.0)


@dataclass(frozen=True)
class Design:
    """What default gains for an arm are derived from (see :mod:`arm3dof.controllers.gains`).

    The laws' feedback is diagonal (one gain per joint) while the arm is coupled: under a
    torque vector ``diag(d) x`` the joint accelerations are ``M⁻¹ diag(d) x``, whose modes
    respond ``λ`` times as fast as a lone joint of inertia ``d``, with ``λ`` between the
    extreme eigenvalues of ``diag(d)^½ M⁻¹(q) diag(d)^½`` over the configurations the arm
    passes. A diagonal law's slowest mode is then ``λ_min`` times slower than designed and its
    fastest ``λ_max`` times faster; the second must stay stable at the control period ``h``.
    :meth:`pd_rates` turns that into gains.

    Attributes:
        inertia: effective inertia of each joint ``d = 1 / (M⁻¹(q0))_jj`` at the start
            configuration [kg·m² or kg], shape (n,): the inertia a joint feels with the
            others free, the scale of every default gain.
        h: the control period [s].
        torque_limit: the torque limits [N·m], (n,), or None (no cap from them).
        wn: the closed-loop bandwidth the defaults aim at [rad/s].
        zeta: the damping ratio they aim at.
        lam_min, lam_max: the extreme eigenvalues of ``diag(d)^½ M⁻¹(q) diag(d)^½`` over the
            sampled configurations (1 and 1 for one decoupled joint of inertia ``d``).
        locked_max: the largest ``M_jj(q)`` over the sampled configurations [kg·m²], (n,),
            the inertia of joint j with the others locked (None: ``inertia``).
        reach: the position error the torque limits are checked against [rad] (the any-arm
            scenarios' step is 0.3 rad).
        rate_min: the slowest decay rate [1/s] the defaults accept before raising the
            velocity gain (1/s: a step settles to 2 % in about 4–5 s).
    """

    inertia: np.ndarray
    h: float = 0.01
    torque_limit: np.ndarray | None = None
    wn: float = 10.0
    zeta: float = 1.5
    lam_min: float = 1.0
    lam_max: float = 1.0
    locked_max: np.ndarray | None = None
    reach: float = 0.3
    rate_min: float = 1.0

    #: the largest ``λ_max b h`` the defaults allow, ``b`` the velocity gain per unit of
    #: inertia [1/s]: a zero-order-held velocity loop ``v_{k+1} = (1 − λ b h) v_k`` is stable
    #: below 2; 1.5 keeps a margin for the position loop and the model's variation.
    RHO: ClassVar[float] = 1.5

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(np.asarray(self.inertia).size)

    def pd_rates(self) -> tuple[float, float]:
        """The per-unit-inertia gains ``(a [1/s²], b [1/s])`` of a diagonal PD law
        ``τ = −d (a e + b ė)`` (Kp = a d, Kd = b d) for this arm.

        A mode ``λ`` has the characteristic polynomial ``p² + λ b p + λ a``; its decay rate
        is at most ``λ b / 2``, and for ``λ → ∞`` it tends to ``a / b``. The velocity gain is
        the textbook ``b = 2 ζ ωn`` (for one decoupled joint, ``λ = 1``: ``Kp = d ωn²``,
        ``Kd = 2 ζ d ωn``), raised to ``2 rate_min / λ_min`` where that is too slow for the
        slowest mode, and capped at ``RHO / (λ_max h)`` so the fastest stays stable at the
        control period. Then ``a = min(ωn² / λ_min, b² λ_min / 2)``: the second puts the
        slowest mode at damping 1/√2, which maximises the slowest decay rate of all modes
        given ``b`` (``b λ_min / 2`` [1/s], at the cap about ``RHO / (2 h κ)`` with
        ``κ = λ_max / λ_min``).
        """
        lam_min, lam_max = float(self.lam_min), float(self.lam_max)
        b = max(2.0 * self.zeta * self.wn, 2.0 * self.rate_min / lam_min)
        b = min(b, self.RHO / (lam_max * self.h))
        a = min(self.wn**2 / lam_min, 0.5 * b * b * lam_min)
        return a, b

    def pd_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-joint ``(Kp [N·m/rad], Kd [N·m·s/rad])`` of :meth:`pd_rates`, with ``Kp`` capped
        so that ``Kp · reach`` stays within the torque limits."""
        d = np.asarray(self.inertia, dtype=float)
        a, b = self.pd_rates()
        kp = a * d
        if self.torque_limit is not None:
            lim = np.broadcast_to(np.asarray(self.torque_limit, dtype=float), d.shape)
            kp = np.where(lim > 0, np.minimum(kp, lim / self.reach), kp)
        return kp, b * d

    def slowest_rate(self) -> float:
        """A lower estimate of the decay rate of the slowest closed-loop mode of
        :meth:`pd_rates` [1/s]: ``min(a / b, b λ_min / 2)``."""
        a, b = self.pd_rates()
        return min(a / b, 0.5 * b * float(self.lam_min))


class Controller(ABC):
    """A batched joint-space controller and its spec (class attributes).

    Args:
        model: dynamics of the controller's model (used for the feed-forward).
        gains: gain name -> scalar (all joints), ``(n,)`` (per joint) or ``(B, n)`` (one row
            per run of the batch). Names and sign rules are in ``gain_names``/``nonnegative``.
        law: ``"thesis"`` (the thesis's law, default) or ``"full"`` (adds the
            equivalent-control term ``−M c∘ė`` its Lyapunov argument needs; sliding-mode
            laws only).
        switching: ``"sign"``, ``"tanh"`` (``tanh(s/eps)``) or ``"sat"``.
        eps: boundary-layer width of tanh/sat [rad/s]; default ``default_eps``.
        torque_limit: per-joint saturation ``|u| <= limit`` [N·m], scalar or ``(n,)``.
        anti_windup: with torque limits, stop integrating while saturated (default True).

    Raises:
        InvalidGains: a gain is missing, unknown, of the wrong shape, non-finite or negative
            (the message names the gain and the joint), or an option the law does not take.
    """

    # -- the spec -------------------------------------------------------------------------
    #: registry name: a lower-case identifier (``--controller NAME``)
    name: ClassVar[str]
    #: how tables, legends and reports show it (default: the name in capitals)
    label: ClassVar[str] = ""
    #: one line for ``arm3dof controllers`` and the CLI's help
    summary: ClassVar[str] = ""
    #: gain names in vector order, with a description each (units)
    gain_names: ClassVar[tuple[str, ...]]
    gain_doc: ClassVar[dict[str, str]] = {}
    #: gains that must be > 0 (all others must be >= 0)
    strictly_positive: ClassVar[frozenset[str]] = frozenset()
    #: the options of :data:`OPTIONS` this law takes
    options: ClassVar[frozenset[str]] = frozenset({"torque_limit", "anti_windup"})
    #: whether it has a sliding variable ``s = c∘e + ė`` (recorded in the result)
    has_surface: ClassVar[bool] = False
    #: boundary layer of tanh/sat when ``eps`` is not given [rad/s]
    default_eps: ClassVar[float] = 1.0
    #: whether the thesis's PSO vector shares each gain between the joints (PID)
    shared_vector: ClassVar[bool] = False
    #: the torque weight ``w`` of the cost J (4.25)
    cost_weight: ClassVar[float] = 0.05
    #: PSO iterations of a tuning run (swarm 50)
    iterations: ClassVar[int] = 40
    #: PSO bounds off the thesis's presets: these factors times the default gains
    bound_factors: ClassVar[tuple[float, float]] = (0.2, 5.0)
    #: the thesis's tuned gains for its arm (Tables 4.1–4.3), or None
    thesis_gains: ClassVar[Mapping[str, GainArray] | None] = None
    #: the thesis's PSO bounds (lower, upper) of its gain vector, or None
    thesis_bounds: ClassVar[tuple[Sequence[float], Sequence[float]] | None] = None
    #: the thesis's step figures per joint (rise [s], settling [s], overshoot [%],
    #: undershoot [%]), Tables 5.3–5.15, or None
    thesis_step: ClassVar[tuple[tuple[float, float, float, float], ...] | None] = None
    #: the gains that form the super-twisting pair (on |s|^½ sw(s), and integrated), which
    #: ``arm3dof certify`` checks against the published conditions; None: not super-twisting
    twisting_gains: ClassVar[tuple[str, str] | None] = None
    #: the switching gain whose reaching condition ``arm3dof certify`` checks (None: none)
    reaching_gain: ClassVar[str | None] = None
    #: a fixed plot colour, or None (one is handed out)
    color: ClassVar[str | None] = None
    #: the spec that loads this class again (set by the registry)
    source: ClassVar[str] = ""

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
        rate = design.slowest_rate()
        if rate >= SLOW_RATE:
            return None
        return (f"with diagonal gains this arm's slowest mode decays at about {rate:.2g} 1/s "
                f"at h = {design.h:g} s (its joints are coupled: λ_max/λ_min = "
                f"{design.lam_max / design.lam_min:.0f}), so the default gains may leave "
                "joints unsettled after 10 s (computed torque, ctc, decouples the joints and "
                "does not depend on it)")

    @classmethod
    def default_bounds(cls, design: Design,
                       per_joint: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """PSO bounds ``bound_factors ×`` :meth:`default_gains`, in the vector order of
        :meth:`vector_layout` (a shared gain spans the joints' range)."""
        gains = cls.default_gains(design)
        lo_f, hi_f = cls.bound_factors
        lower, upper = [], []
        for g, size in cls.vector_layout(design.n, per_joint):
            x = np.broadcast_to(np.asarray(gains[g], dtype=float), (design.n,))
            lo, hi = lo_f * x, hi_f * x
            if size == 1:
                lo, hi = lo.min(keepdims=True), hi.max(keepdims=True)
            lower.append(lo)
            upper.append(hi)
        return np.concatenate(lower), np.concatenate(upper)

    @classmethod
    def select_options(cls, options: Mapping[str, Any]) -> dict[str, Any]:
        """The entries of ``options`` this law takes, without the unset (None) ones."""
        unknown = sorted(set(options) - set(OPTIONS))
        if unknown:
            raise ConfigError(f"unknown controller option(s) {unknown}; allowed: "
                              f"{', '.join(OPTIONS)}")
        return {k: v for k, v in options.items() if k in cls.options and v is not None}

    # -- an instance ----------------------------------------------------------------------
    def __init__(
        self,
        model: Dynamics,
        gains: Mapping[str, GainArray],
        *,
        law: Literal["thesis", "full"] = "thesis",
        switching: Switching = "tanh",
        eps: float | None = None,
        torque_limit: GainArray | None = None,
        anti_windup: bool = True,
    ) -> None:
        self.model = model
        self.anti_windup = bool(anti_windup)
        self.n = model.nv
        given = {"law": law != "thesis", "switching": switching != "tanh",
                 "eps": eps is not None, "torque_limit": torque_limit is not None,
                 "anti_windup": not anti_windup}
        foreign = [k for k, set_ in given.items() if set_ and k not in self.options]
        if foreign:
            why = (" (law, switching and eps shape a sliding-mode law's surface term)"
                   if set(foreign) & {"law", "switching", "eps"} else "")
            raise InvalidGains(f"{self.name} takes no {', '.join(foreign)} option{why}; it "
                               f"takes {', '.join(sorted(self.options)) or 'none'}")
        unknown = sorted(set(gains) - set(self.gain_names))
        missing = [g for g in self.gain_names if g not in gains]
        if unknown or missing:
            raise InvalidGains(
                f"{self.name}: gains {self.gain_names} are required"
                + (f"; unknown: {unknown}" if unknown else "")
                + (f"; missing: {missing}" if missing else "")
            )
        arrays = {g: self._check_gain(g, gains[g]) for g in self.gain_names}
        self.batch = max((a.shape[0] for a in arrays.values()), default=1)
        for g, a in arrays.items():
            if a.shape[0] not in (1, self.batch):
                raise InvalidGains(
                    f"{self.name}: gain {g!r} has {a.shape[0]} rows, others have {self.batch}"
                )
        self.gains = {g: np.ascontiguousarray(np.broadcast_to(a, (self.batch, self.n)))
                      for g, a in arrays.items()}
        if law not in ("thesis", "full"):
            raise InvalidGains(f"law must be 'thesis' or 'full', got {law!r}")
        if switching not in SWITCHING:
            raise InvalidGains(f"switching must be one of {SWITCHING}, got {switching!r}")
        self.law, self.switching = law, switching
        self.eps = float(self.default_eps if eps is None else eps)
        if not self.eps > 0:
            raise InvalidGains(f"eps must be > 0, got {self.eps}")
        self.torque_limit: np.ndarray | None = None
        if torque_limit is not None:
            lim = np.broadcast_to(np.asarray(torque_limit, dtype=float), (self.n,)).copy()
            if not np.all(lim > 0):
                raise InvalidGains(f"torque limits must be > 0 N·m, got {lim.tolist()}")
            self.torque_limit = lim
        self.h = 0.01
        self.wrap: np.ndarray | None = None
        self.ops: Ops = NumpyOps(model, self.batch)
        self.state: dict[str, np.ndarray] = {}

    # -- gains ---------------------------------------------------------------------------
    def _check_gain(self, g: str, value: GainArray) -> np.ndarray:
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InvalidGains(f"{self.name}: gain {g!r} is not numeric: {value!r}") from None
        if a.ndim == 0 or (a.ndim == 1 and a.size == 1):
            a = np.full((1, self.n), float(a.reshape(-1)[0]))
        elif a.ndim == 2 and a.shape[1] == 1 and self.n != 1:
            a = np.repeat(a, self.n, axis=1)
        elif a.ndim == 1:
            if a.size != self.n:
                raise InvalidGains(
                    f"{self.name}: gain {g!r} has {a.size} values; give 1 (all joints) "
                    f"or {self.n} (one per joint)"
                )
            a = a[None, :]
        elif a.ndim != 2 or a.shape[1] != self.n:
            raise InvalidGains(f"{self.name}: gain {g!r} must be (B, {self.n}), got {a.shape}")
        for row in a:
            for j, x in enumerate(row):
                if not np.isfinite(x):
                    raise InvalidGains(f"{self.name}: gain {g!r} of joint {j + 1} is {x}")
                if g in self.strictly_positive and not x > 0:
                    raise InvalidGains(
                        f"{self.name}: gain {g!r} of joint {j + 1} must be > 0, got {x}"
                    )
                if x < 0:
                    raise InvalidGains(
                        f"{self.name}: gain {g!r} of joint {j + 1} must be >= 0, got {x}"
                    )
        return a

    @classmethod
    def vector_layout(cls, n: int, per_joint: bool = False) -> list[tuple[str, int]]:
        """How a flat gain vector (PSO's particle) maps to gains: ``[(name, size), ...]``.

        Each gain takes ``n`` entries (one per joint), or one shared by all joints for a law
        whose thesis vector is shared (PID) unless ``per_joint``.
        """
        size = 1 if cls.shared_vector and not per_joint else n
        return [(g, size) for g in cls.gain_names]

    @classmethod
    def vector_size(cls, n: int, per_joint: bool = False) -> int:
        return sum(size for _, size in cls.vector_layout(n, per_joint))

    @classmethod
    def gains_from_vector(cls, x: np.ndarray, n: int,
                          per_joint: bool = False) -> dict[str, np.ndarray]:
        """Split flat vectors ``(B, p)`` or ``(p,)`` into gains of shape ``(B, size)``."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        layout = cls.vector_layout(n, per_joint)
        p = sum(size for _, size in layout)
        if x.shape[1] != p:
            names = ", ".join(f"{g}[{s}]" for g, s in layout)
            raise InvalidGains(
                f"{cls.name}: a gain vector for {n} joints has {p} entries ({names}), "
                f"got {x.shape[1]}"
            )
        out, i = {}, 0
        for g, size in layout:
            out[g] = x[:, i : i + size]
            i += size
        return out

    def gains_as_vector(self, per_joint: bool = False) -> np.ndarray:
        """The gains as flat vectors, shape (B, p) (inverse of :meth:`gains_from_vector`)."""
        parts = [self.gains[g][:, :size] for g, size in self.vector_layout(self.n, per_joint)]
        return np.concatenate(parts, axis=1)

    # -- evaluation ----------------------------------------------------------------------
    #: names of the law's internal state (integrals, adapted gains), each (n,) per run
    state_names: ClassVar[tuple[str, ...]] = ()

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
        ``θ̈r − c∘ė`` (``full``), from the controller's model; ``g`` the gains."""
        acc = a_ref - g["c"] * (v - v_ref) if self.law == "full" else a_ref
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
        update is then skipped for that run and joint, so the integral cannot wind up while
        the actuator saturates. None without torque limits (or without anti-windup).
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
        :meth:`control` gets this; one written directly here runs on the NumPy path only.
        """
        u, s, self.state = self.control(self.ops, self.gains, self.state, q, v, q_ref,
                                        v_ref, a_ref)
        return u, s

    def switching_df(self, amplitude: float, root: bool = False) -> float:
        """The describing function of ``sw(s)`` (or, with ``root``, of ``|s|^½ sw(s)``) at
        ``amplitude`` [rad/s], for this law's switching and eps; cached per amplitude."""
        from ..describing import static_df

        cache: dict[tuple[float, bool], float] = self.__dict__.setdefault("_df_cache", {})
        key = (float(amplitude), root)
        if key not in cache:
            def f(x: np.ndarray) -> np.ndarray:
                sw = switch(x, self.switching, self.eps)
                return np.sqrt(np.abs(x)) * sw if root else sw

            cache[key] = static_df(f, amplitude)
        return cache[key]

    def harmonic_gain(self, joint: int, amplitude: float, omega: float) -> complex | None:
        """The law's describing function at ``joint``: the first-harmonic gain from
        ``s = A sin ωt`` (``amplitude`` [rad/s], ``omega`` [rad/s]) to ``−u`` about the
        feed-forward [N·m/(rad/s)], for the limit-cycle prediction of
        :mod:`arm3dof.describing`; None for a law without one (the default)."""
        return None
