"""The interfaces every plugin implements: Hand, Sensor, Estimator, Controller, Task, Arm.

Conventions (see docs/architecture.md):

* SI units everywhere: metres, radians, seconds. Vendor units live only inside drivers.
* ``q`` is the vector of the N *controlled* joints, in the order of
  :attr:`HandInfo.joints`. It is a position command space: the Jacobian the
  estimator learns maps command increments to pen-tip motion.
* ``x`` is the pen tip in the paper frame (x, y in the paper plane, z up), a 3-vector.
  A task controls a subset of its axes (``HandInfo.task_axes``: "xy" or "xyz").
* Time comes from measurement timestamps, never from scattered clock reads.

Every plugin class has a nested frozen dataclass ``Config`` and is constructed
as ``Plugin(config)``; what it needs from the rest of the system is handed to it
in ``open``/``reset``. Before a run starts, the runner sets ``run_dir`` on every
part to the run folder, where a plugin may write files of its own (a preview video,
an ink image); it stays None outside a run.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Measurement:
    """One pen-tip observation.

    t: capture time of the observation (s), on the loop's clock (the simulation's time
        on a :class:`SimulatedHand`, else :meth:`Sensor.now`): when the image was
        exposed, not when it reached the loop. The loop measures every measurement's age
        as ``now - t`` when it acts on it.
    x: pen tip in the paper frame (m), shape (3,). Meaningless when ``valid`` is False.
    valid: False when this update carries no usable position (marker lost, dropout).
    truth: the true tip at capture time where the sensor knows it (simulation), else None.
        Used only for metrics, never by estimation or control.
    raw: where ``x`` is filtered (a tracker's smoothed output), the unfiltered observation
        at ``t``; NaN when this frame had none (the filter coasted or rejected it). The loop
        estimates J and the sensor's noise from ``raw`` and controls on ``x``: a filter's
        errors stay correlated over its time constant, which a least-squares estimator
        mistakes for motion and a noise measure from neighbouring frames does not see.
        None (the default): ``x`` is unfiltered and serves both.
    """

    t: float
    x: np.ndarray
    valid: bool = True
    truth: np.ndarray | None = None
    raw: np.ndarray | None = None


@dataclass(frozen=True)
class HandInfo:
    """What the loop needs to know about a hand, fixed once it is open.

    joints: names of the N controlled joints, in command order.
    lower, upper: command range of each controlled joint (rad), shape (N,).
    max_rate: per-joint command rate limit (rad/s), shape (N,).
    q_grip: the grip pose q0 the run starts from and the posture term pulls to, (N,).
    grip_poses: (K, N) grasp-preserving poses for the excitation sweep.
    task_axes: "xy" or "xyz", which tip coordinates the task controls.
    grip_box: (N,) largest allowed distance of each command from q_grip (rad), or None:
        a model-free limit that keeps the fingers where the grasp holds.
    limits: the hand's own safety limits (objects with ``apply(q_next, q_cmd, dt) -> q``),
        applied after the loop's rate, range and grip-box limits (:mod:`jacctl.limits`).
    """

    joints: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    max_rate: np.ndarray
    q_grip: np.ndarray
    grip_poses: np.ndarray
    task_axes: str = "xyz"
    grip_box: np.ndarray | None = None
    extra: dict = field(default_factory=dict)
    limits: tuple = ()

    @classmethod
    def for_plant(cls, n: int, task_axes: str = "xyz", q0=None, lower=-np.inf,
                  upper=np.inf, max_rate=np.inf, joints=None) -> HandInfo:
        """The least a controller needs of a plant that is not a hand (docs/library.md):
        ``n`` joints, the task axes (any of "x", "y", "z", in order), and ``q0``, the
        posture the nullspace term pulls to (default zeros). No grip, no grip poses;
        ranges and rates (scalars or (n,)) unbounded unless given, for the caller's own
        limits (:class:`jacctl.RangeLimit`, :class:`jacctl.RateLimit`)."""
        from .errors import ConfigError

        if task_axes not in ("x", "y", "z", "xy", "xz", "yz", "xyz"):
            raise ConfigError(f"task_axes={task_axes!r}: choose axes among x, y, z, in order")
        q0 = np.zeros(n) if q0 is None else np.asarray(q0, float)
        if n < 1 or q0.shape != (n,):
            raise ConfigError(f"HandInfo.for_plant: q0 has shape {q0.shape}, expected ({n},)")

        def full(v):
            return np.broadcast_to(np.asarray(v, float), (n,)).copy()

        return cls(joints=tuple(joints or (f"q{i}" for i in range(n))), lower=full(lower),
                   upper=full(upper), max_rate=full(max_rate), q_grip=q0.copy(),
                   grip_poses=np.zeros((0, n)), task_axes=task_axes)

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def axes(self) -> list[int]:
        return ["xyz".index(a) for a in self.task_axes]


@dataclass(frozen=True)
class Timing:
    """The loop's timing as measured from timestamps (settle and excitation phases).

    period: median time between two captures the loop acted on (s).
    age: median age of a measurement when the loop acts on it, ``now - t`` (s): the
        sensor's latency as the loop sees it, including any transport and jitter.
    age_p95: 95th percentile of that age (s).
    noise: the tip measurement's noise, standard deviation per axis (m), measured from the
        data: each measurement's residual against the straight line through its two
        neighbours in time (motion over two frames is nearly straight, noise is not),
        scaled to a single measurement's spread, robustly (median absolute residual).
        0 when not measured yet.
    span: median time an estimation pair spans (s, ``run.pair_s`` rounded to captures);
        0 when not measured yet (then the period).
    plant: the joints' own delay in answering a command, dead time + first-order lag (s),
        measured during the excitation (:class:`jacctl.timing.PlantMeter`); 0 when the
        joints are where they were told to be, or not measured (``run.plant = false``).
    scale: J's scale from the excitation, rms tip motion per rad of joint motion and axis
        (m/rad, :class:`jacctl.timing.PlantMeter`); 0 when not measured yet.
    """

    period: float
    age: float
    age_p95: float
    noise: float = 0.0
    span: float = 0.0
    plant: float = 0.0
    scale: float = 0.0

    @property
    def delay(self) -> float:
        """Time from a command to the first measurement that shows most of its effect (s):
        capture interval + age + the joints' response time."""
        return self.period + self.age + self.plant


class Hand(ABC):
    """A robot hand holding a pen: reads its controlled joints and takes position commands.

    Class attribute ``default_sensor`` names the sensor a run uses when none is given,
    ``default_arm`` the arm (``"none"``: the hand stands still, today's hardware).
    """

    run_dir: Path | None = None

    info: HandInfo
    default_sensor: str = "ground-truth"
    default_arm: str = "none"

    @classmethod
    def recommended(cls, config) -> dict[str, dict]:
        """Settings this hand suggests for the other plugins, by ``kind.name``, e.g.
        ``{"estimator.rls": {"p_init": 6e-5}}``; a user's own settings win. Default: none."""
        return {}

    @abstractmethod
    def open(self, rng: np.random.Generator) -> HandInfo:
        """Connect (or build the simulation), establish the grip, and return the hand's info."""

    @abstractmethod
    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured positions and velocities of the controlled joints (rad, rad/s)."""

    @abstractmethod
    def command(self, q: np.ndarray) -> None:
        """Send absolute position targets for the controlled joints (rad)."""

    def hold(self) -> None:
        """Hold still where the last command left the hand (keeps the grip force)."""

    def on_phase(self, phase: str) -> None:
        """Told when the loop enters a phase: "excite", "track" (e.g. bring the paper up)."""

    def close(self) -> None:
        """Release resources; a hardware hand holds its position and disconnects."""

    def true_tip(self) -> np.ndarray | None:
        """The true pen tip (paper frame, m) where the hand knows it (simulation), else None.
        Return an array the caller may keep (a copy, not a view of live simulation data)."""
        return None

    def limits(self, info: HandInfo) -> list:
        """Extra safety limits (see :mod:`jacctl.limits`) applied to every command after the
        loop's own; default none."""
        return []

    def pen_held(self) -> bool:
        """False once the hand knows the pen has been lost (simulation); True otherwise."""
        return True

    def touching(self) -> bool | None:
        """Whether the pen tip touches the paper now (a simulated sheet knows; a real hand
        may have a contact sensor), or None where nobody knows. Logged every step
        (``steps.csv`` column ``contact``); ``page.png`` draws only what touched."""
        return None

    def summary(self, t: np.ndarray, x_ref: np.ndarray, x: np.ndarray) -> dict:
        """Extra ``summary.json`` entries (e.g. a disturbance's recovery) from the tracking
        phase: t is the run time of each step (s), x_ref and x are (T, 3) tips. Default: none."""
        return {}


class SimulatedHand(Hand):
    """A hand whose time advances only when asked: sensors drive it forward."""

    @property
    @abstractmethod
    def time(self) -> float:
        """Simulation time (s)."""

    @abstractmethod
    def advance(self, t: float) -> None:
        """Step the simulation until its time reaches ``t``."""


class Sensor(ABC):
    """Pen-tip measurements. ``read`` blocks until the next update: the sensor is the clock."""

    run_dir: Path | None = None

    def check(self, hand: Hand) -> None:
        """Raise :class:`jacctl.JacctlError` if this sensor cannot serve ``hand``.

        Called before the hand is opened, so nothing moves for an impossible pairing.
        """

    @abstractmethod
    def open(self, hand: Hand, rng: np.random.Generator) -> None:
        """Start delivering; a sensor may need the hand (a simulated camera or ground truth)."""

    @abstractmethod
    def read(self) -> Measurement:
        """The next measurement; ``valid=False`` when none arrived within one period."""

    @property
    @abstractmethod
    def period(self) -> float:
        """Nominal time between updates (s)."""

    def close(self) -> None:
        """Stop delivering."""

    def now(self) -> float:
        """The current time on the clock that stamps :attr:`Measurement.t` (s).

        Default: a monotonic clock, the one a webcam source stamps its frames with. On
        hardware the loop stamps every command it sends with this clock; on a
        :class:`SimulatedHand` it uses the simulation's time instead, which simulated
        sensors stamp their captures with.
        """
        return time.monotonic()

    @property
    def max_latency(self) -> float:
        """The largest capture-to-delivery delay this sensor is set up to produce (s),
        checked against the loop's stale limit before the hand moves. Default 0."""
        return 0.0

    def summary(self) -> dict:
        """Statistics for ``summary.json`` under ``sensor_stats`` (frame counts, timing)."""
        return {}


class Estimator(ABC):
    """Online estimate of the task Jacobian J (m x N), with ``xdot ~= J @ qdot``."""

    run_dir: Path | None = None

    @abstractmethod
    def reset(self, m: int, n: int) -> None:
        """Start from no knowledge (J = 0) for an m-dimensional task and N joints."""

    @abstractmethod
    def update(self, qdot: np.ndarray, xdot: np.ndarray, qdot_meas: np.ndarray) -> bool:
        """Fold in one pair; return whether it was used.

        qdot: the command motion executed between the two capture times of this pair,
            divided by their interval (the regressor; the loop pairs it from its
            timestamped command history, see docs/architecture.md "Timing").
        xdot: observed task velocity over the same interval.
        qdot_meas: measured joint velocity, used only to gate the update.
        """

    @property
    @abstractmethod
    def J(self) -> np.ndarray:
        """The current estimate, shape (m, N)."""

    def set_timing(self, timing: Timing) -> None:
        """Told the loop's measured :class:`Timing` (period, age, tip noise) when the
        excitation starts (measured over the settle) and again when tracking starts
        (measured over settle and excitation).

        An estimator whose step must follow the sensor's noise and rate derives it here
        (``rls`` does); the default ignores it.
        """


class Controller(ABC):
    """Turns the reference, the measured tip and the current J into the next joint command."""

    run_dir: Path | None = None

    @abstractmethod
    def reset(self, info: HandInfo, q0: np.ndarray) -> None:
        """Prepare for tracking from grip pose ``q0`` within the hand's limits."""

    def set_timing(self, timing: Timing) -> None:
        """Told the loop's measured :class:`Timing` when tracking starts (before ``reset``).

        A controller whose gains must fall with the loop's delay derives them here
        (``damped-pinv`` does); the default ignores it.
        """

    @abstractmethod
    def step(
        self,
        J: np.ndarray,
        x: np.ndarray,
        x_ref: np.ndarray,
        xdot_ref: np.ndarray,
        q_cmd: np.ndarray,
        q: np.ndarray,
        dt: float,
    ) -> np.ndarray:
        """The next absolute command (N,).

        x: the tip on the task axes where the loop predicts it is now (the delayed
            measurement moved by the commands sent since its capture, through J; the
            plain measurement when ``run.predict`` is off).
        x_ref, xdot_ref: reference and reference velocity on the task axes.
        q_cmd: the last command sent; q: the measured joints; dt: time since the last step.
        """


class Task(ABC):
    """A reference path for the pen tip, anchored where the tip is when tracking starts."""

    run_dir: Path | None = None

    @abstractmethod
    def reset(self, x0: np.ndarray, reach: np.ndarray | None = None) -> None:
        """Anchor the path at tip position ``x0`` (paper frame, 3-vector).

        reach: (2, 3) lower and upper corners of the box the tip visited during the
        excitation (the writable region the loop measured), or None if unknown. A
        task that cannot fit raises :class:`jacctl.JacctlError`.
        """

    @abstractmethod
    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired tip position and velocity (3-vectors) at ``t`` s into tracking."""

    @property
    @abstractmethod
    def duration(self) -> float:
        """Tracking time this task needs (s)."""

    def summary(self, t: np.ndarray, x_ref: np.ndarray, x: np.ndarray) -> dict:
        """Extra ``summary.json`` entries from the tracking phase (t since tracking start,
        references and true tips, (T, 3), m), e.g. per-letter errors. Default: none."""
        return {}

    # pen up / pen down and the arm (docs/architecture.md "The arm"); defaults: no arm
    def use_arm(self, arm: "ArmInfo") -> None:
        """Told, before :meth:`reset`, what the run's arm can do (lift the pen, move the
        base). Default: ignored (the pen stays down, the base still)."""

    def arm_plan(self) -> list[tuple[float, float, np.ndarray]]:
        """The arm's moves after :meth:`reset`: ``(t0, duration, offset)`` in tracking time,
        in order; the loop starts each at ``t0``. Default: none."""
        return []

    def needs_arm(self) -> bool:
        """Whether the run's arm has anything to do (lifts between strokes, moves between
        letters), asked before the hand opens; when not, the loop leaves the arm out and
        the hand stands as it would without one. Default: a task that plans moves does."""
        return type(self).arm_plan is not Task.arm_plan

    def arm_offset(self, t: float) -> np.ndarray:
        """The base offset the plan has at ``t`` (3,); :meth:`reference` includes it."""
        return np.zeros(3)

    def pen_down(self, t: float) -> bool:
        """Whether the plan has the pen on the paper (writing) at ``t``."""
        return True


@dataclass(frozen=True)
class ArmInfo:
    """What a task needs to know of the arm to plan pen lifts and letter-to-letter moves.

    moves: the arm can move the hand's base in the paper plane (letters are then placed
        anywhere on the sheet, each written inside the fingers' reach).
    lift: how far the arm lifts the pen between strokes (m); 0 = it cannot lift.
    speed: the largest speed of a move (m/s).
    settle_s: rest after each move, pen down, before it writes again (s); the estimator
        does not learn while the arm moves (the tip's motion then is not the fingers') and
        learns again through the settle (the paper's contact).
    reach: largest offset from the start the arm may take in each axis (m).
    press: how far below the start the arm sets the pen down to write (m): the sheet is
        compliant, the arm presses the pen into it (0: it writes at the start height).
    """

    moves: bool = False
    lift: float = 0.0
    speed: float = 0.01
    settle_s: float = 0.3
    reach: float = 0.0
    press: float = 0.0


class Arm(ABC):
    """Positions the hand's base: a rigid offset in the paper frame, lifts and lowers.

    The paper's arm "moved the hand between letters and did nothing else": it never
    writes. Offsets are translations (m, paper frame, z up) of the hand's base from where it
    was when the arm opened. ``move`` starts a smooth move and returns at once; ``where``
    reports where the base is now. A hardware arm implements them with its vendor SDK
    (docs/plugins.md, "An arm").
    """

    run_dir: Path | None = None
    info: ArmInfo = ArmInfo()

    def attach(self, hand: Hand) -> None:
        """Called before the hand opens: raise :class:`jacctl.JacctlError` if this arm cannot
        carry ``hand``; a simulated arm prepares the hand's scene here."""

    def open(self, hand: Hand) -> None:
        """Called once the hand is open (the grip made): take the base's start pose."""

    @abstractmethod
    def move(self, offset: np.ndarray, duration: float) -> None:
        """Start moving the base to ``offset`` (3,) over ``duration`` s, at rest at both
        ends (a raised-cosine profile or the arm's own smooth motion); returns at once."""

    @abstractmethod
    def where(self) -> np.ndarray:
        """The base's offset now (3,), as the arm measures it."""

    def moving(self) -> bool:
        """Whether a move is under way."""
        return False

    def lift(self, height: float, duration: float) -> None:
        """Lift the pen: the base ``height`` m above where it is."""
        self.move(self.where() + np.array([0.0, 0.0, height]), duration)

    def lower(self, height: float, duration: float) -> None:
        """Set the pen down again: the base ``height`` m below where it is."""
        self.move(self.where() - np.array([0.0, 0.0, height]), duration)

    def close(self) -> None:
        """Stop; a hardware arm holds where it is."""
