"""The ORCA hand driver: :class:`OrcaHand` (see the package docstring and docs/orca.md)."""

from __future__ import annotations

import atexit
import importlib.util
import math
import os
import threading
import time
import weakref
from collections import deque
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from jacctl import Hand, HandInfo, JacctlError, param

from ..axes import axes_of, deprecated_task
from .grips import ALL_JOINTS, HELD_JOINTS, WRITING_JOINTS, _one_line, load_grips
from .lag import command_lag
from .port import _gentle_ports, _keep_torque, _poll_gently, _quiet, _release, log

MODELS = (
    "orcahand-right", "orcahand-left", "orcahand-joint-right", "orcahand-joint-left",
    "orcahand-touch-right", "orcahand-touch-left", "orcahand-full-right", "orcahand-full-left",
)
INSTALL_HINT = "pip install 'jacctl[orca]'"


class OrcaHand(Hand):
    """ORCA hand over serial (orca-core), 10 joints, command streaming with a rate limit."""

    default_sensor = "aruco"  # the desk webcam; a real hand has no ground truth

    @staticmethod
    def recommended(config) -> dict[str, dict]:
        """The ArUco sensor reads a webcam on this hand (its default source renders a scene)."""
        return {"sensor.aruco": {"source": "webcam"}}

    @dataclass(frozen=True)
    class Config:
        axes: str = param("xy", "task axes the pen tip is controlled in", choices=("xy", "xyz"))
        task: str = deprecated_task()
        port: str = param("", "motor bus serial port, e.g. /dev/ttyUSB0; empty = auto-detect")
        folder: str = param("~/.jacctl/orca",
                            "user folder of config.yaml, calibration.yaml and grips.json")
        config: str = param("", "orca-core config.yaml; empty = <folder>/config.yaml if it "
                                "exists, else the bundled model (read only)")
        model: str = param("orcahand-right", "bundled orca-core v2 model used without a "
                                             "config.yaml", choices=MODELS)
        calibration: str = param("", "calibration.yaml; empty = <folder>/calibration.yaml")
        grips: str = param("", "grip poses file (JSON); empty = <folder>/grips.json if it "
                               "exists, else defaults from the neutral pose")
        mock: bool = param(False, "use orca-core's in-memory Dynamixel mock instead of a hand")
        max_rate: float = param(0.5, "per-joint command rate limit (rad/s)", "(0, 5]")
        approach_rate: float = param(0.3, "rate limit moving to the grip pose at open (rad/s)",
                                     "(0, 2]")
        stream_hz: float = param(100.0, "command streaming rate (Hz)", "[100, 1000]")
        grip_amplitude: float = param(0.08, "size of the default excitation poses (rad)",
                                      "(0, 0.3]")
        watchdog_s: float = param(0.5, "hold when no command came for this long (s); 0 = off",
                                  "[0, 10]")
        connect_timeout: float = param(5.0, "give up connecting after this long (s)", "(0, 60]")
        release_on_close: bool = param(False, "disable torque when the run ends (the fingers "
                                              "relax, the pen may drop); default: keep holding")

    def __init__(self, config: Config = Config()):
        self.config = config
        if importlib.util.find_spec("orca_core") is None:
            raise JacctlError(f"the orca hand needs the orca-core SDK: {INSTALL_HINT}")
        self._orca = None
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._error: str | None = None
        self.stream_stats: dict = {}
        self._trace: deque = deque()  # (tick time, command, reading) for command_lag

    # ---------------------------------------------------------------- paths
    def paths(self) -> tuple[str | None, str, str | None]:
        """(config.yaml or None for the bundled model, calibration.yaml, grips file or None)."""
        c = self.config
        folder = Path(os.path.expanduser(c.folder))
        cfg = os.path.expanduser(c.config) if c.config else None
        if cfg is None and (folder / "config.yaml").exists():
            cfg = str(folder / "config.yaml")
        if cfg is not None and not Path(cfg).exists():
            raise JacctlError(f"ORCA config file {cfg} does not exist")
        cal = (os.path.expanduser(c.calibration) if c.calibration
               else str(folder / "calibration.yaml"))
        grips = os.path.expanduser(c.grips) if c.grips else None
        if grips is None and (folder / "grips.json").exists():
            grips = str(folder / "grips.json")
        return cfg, cal, grips

    # ----------------------------------------------------------------- open
    def _load(self, cfg_path, cal_path):
        try:
            from orca_core import load_hand
        except ImportError as exc:
            raise JacctlError(f"orca-core could not be imported ({_one_line(exc)}): "
                              f"{INSTALL_HINT}") from None
        try:
            with _quiet():
                orca = load_hand(
                    config_path=cfg_path, calibration_path=cal_path,
                    model_name=None if cfg_path else self.config.model,
                    mock=self.config.mock, engage_feedback=False, engage_sensors=False)
        except (OSError, ValueError) as exc:
            raise JacctlError(f"ORCA config {cfg_path or self.config.model}: "
                              f"{_one_line(exc)}") from None
        missing = [j for j in ALL_JOINTS if j not in orca.config.joint_ids]
        if missing:
            raise JacctlError(f"ORCA config {cfg_path or self.config.model} lacks joints "
                              f"{missing}: jacctl needs an orca-core v2 model")
        if self.config.port:
            orca.config = replace(orca.config, port=self.config.port)
        return orca

    def _connect(self, orca) -> None:
        """Connect without prompts; one line and a bounded wait if no hand answers."""
        c = self.config
        if not c.mock and c.port:
            from orca_core.utils.utils import serial_port_exists
            if not serial_port_exists(c.port):
                raise JacctlError(f"no ORCA hand: serial port {c.port} does not exist "
                                  "(check the USB cable, or set hand.mock=true)")
        for attempt in range(CONNECT_ATTEMPTS):
            self._connect_once(orca)
            _poll_gently(orca)
            absent = [j for j in ALL_JOINTS if j in getattr(orca, "absent_joints", [])]
            if not absent:
                return
            # orca-core pings each motor once at connect: one lost status packet leaves a
            # motor out for the session. Let go of the port with torque as it is (the
            # fingers present keep holding) and connect again.
            _keep_torque(orca)
            log.warning("orca: no answer at connect from %s (attempt %d of %d)",
                        ", ".join(absent), attempt + 1, CONNECT_ATTEMPTS)
        raise JacctlError(f"the ORCA hand on {orca.config.port}: no motor answered for "
                          f"{', '.join(absent)} (check power and the motor chain)")

    def _connect_once(self, orca) -> None:
        c = self.config
        result: list = []

        def target():
            try:
                with _quiet(), _gentle_ports():
                    result.append(orca.connect(interactive=False))
            except Exception as exc:  # noqa: BLE001 - reported as one line below
                result.append((False, f"{type(exc).__name__}: {exc}"))

        t = threading.Thread(target=target, name="orca-connect", daemon=True)
        t.start()
        t.join(c.connect_timeout)
        if t.is_alive():
            raise JacctlError(f"no ORCA hand answered within {c.connect_timeout:g} s "
                              f"(port {c.port or 'auto'}); set hand.port=... or hand.mock=true")
        ok, msg = result[0]
        if not ok:
            msg = _one_line(msg).removeprefix("Connection failed on auto: ")
            raise JacctlError(f"no ORCA hand found ({msg}); connect it, set hand.port=... if "
                              "auto-detection fails, or use hand.mock=true")

    def open(self, rng: np.random.Generator) -> HandInfo:
        c = self.config
        cfg_path, cal_path, grips_path = self.paths()
        orca = self._load(cfg_path, cal_path)
        self._connect(orca)
        self._orca = orca
        try:
            if not orca.calibrated:
                raise JacctlError(
                    f"the ORCA hand is not calibrated ({cal_path} has no complete calibration); "
                    "calibrate it with orca-core first (docs/orca.md)")
            with _quiet():
                orca.init_joints(move_to_neutral=False)
            roms = orca.config.joint_roms_dict
            self._lo_all = np.radians([float(roms[j][0]) for j in ALL_JOINTS])
            self._hi_all = np.radians([float(roms[j][1]) for j in ALL_JOINTS])
            n = len(WRITING_JOINTS)
            lower, upper = self._lo_all[:n].copy(), self._hi_all[:n].copy()

            grips = load_grips(grips_path, orca.config.neutral_position, c.grip_amplitude)
            if grips_path is None:
                log.warning("orca: no grips file; using %s", grips.source)
            q_all = np.clip([grips.q_grip[j] for j in ALL_JOINTS], self._lo_all, self._hi_all)
            if c.mock:
                # Mock motors start at 0 rad (a ROM end) and have no dynamics: place the
                # fingers in the grip, as a person places a real hand's fingers on the pen.
                orca.set_joint_positions(dict(zip(ALL_JOINTS, np.degrees(q_all))))
            q_now = self._read_all()
            if q_now is None:
                raise JacctlError("the ORCA hand returned no joint positions (uncalibrated "
                                  "joints or no reply from the motors)")
            self._cmd = np.clip(q_now, self._lo_all, self._hi_all)
            self._target = q_all.copy()
            self._rate = c.approach_rate
            self._q, self._qdot, self._t_read = q_now[:n].copy(), np.zeros(n), time.perf_counter()
            self._last_command = math.inf  # no watchdog while approaching the grip
            self._start_stream()
            # Approach the grip at the approach rate, then switch to the control rate.
            dist = float(np.max(np.abs(self._target - self._cmd)))
            deadline = time.perf_counter() + dist / c.approach_rate + 2.0 + 5.0 / c.stream_hz
            while True:
                self._raise_if_failed()
                with self._lock:
                    reached = np.array_equal(self._cmd, self._target)
                if reached:
                    break
                if time.perf_counter() > deadline:
                    raise JacctlError("the ORCA hand did not reach the grip pose in time")
                time.sleep(0.01)
            with self._lock:
                self._rate = c.max_rate
                self._last_command = time.perf_counter()
        except BaseException:
            self.close()
            raise

        self.info = HandInfo(
            joints=WRITING_JOINTS, lower=lower, upper=upper,
            max_rate=np.full(n, float(c.max_rate)),
            q_grip=q_all[:n].copy(), grip_poses=np.clip(grips.poses, lower, upper),
            task_axes=axes_of(c),
            extra={"grips": grips.source, "held_joints": HELD_JOINTS,
                   "config": cfg_path or f"bundled {c.model}", "calibration": cal_path,
                   "port": orca.config.port, "mock": c.mock},
        )
        return self.info

    # ------------------------------------------------------------- streaming
    def _read_all(self) -> np.ndarray | None:
        """All 17 joints (rad, ALL_JOINTS order), or None if the read failed."""
        d = self._orca.get_joint_position().as_dict()
        if getattr(self._orca, "last_read_ok", True) is False:
            return None
        try:
            return np.radians([float(d[j]) for j in ALL_JOINTS])
        except (KeyError, TypeError):
            return None

    def _start_stream(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._stream, name="orca-stream", daemon=True)
        self._thread.start()
        _OPEN.add(self)

    def _stream(self) -> None:
        period = 1.0 / self.config.stream_hz
        tau = 0.02  # velocity low-pass (s)
        next_t = time.perf_counter()
        t_start, ticks, late, worst, bad_reads, failed = next_t, 0, 0, 0.0, 0, 0
        self._trace = deque(maxlen=int(TRACE_S * self.config.stream_hz))
        try:
            while not self._stop.is_set():
                with self._lock:
                    wd = self.config.watchdog_s
                    if wd and time.perf_counter() - self._last_command > wd:
                        self._target = self._cmd.copy()  # the caller went quiet: hold
                        self._last_command = math.inf
                    step = self._rate * period
                    self._cmd = self._cmd + np.clip(self._target - self._cmd, -step, step)
                    cmd = self._cmd.copy()
                t0 = time.perf_counter()
                self._orca.set_joint_positions(dict(zip(ALL_JOINTS, np.degrees(cmd))))
                q = self._read_all()
                now = time.perf_counter()
                worst = max(worst, now - t0)
                if q is None:
                    bad_reads += 1
                    failed += 1
                    if bad_reads * period > 0.2:
                        raise RuntimeError("no joint reading for 0.2 s")
                else:
                    bad_reads = 0
                    n = len(WRITING_JOINTS)
                    self._trace.append((now, cmd[:n], q[:n]))
                    with self._lock:
                        dt = now - self._t_read
                        if dt > 0:
                            a = dt / (tau + dt)
                            v = (q[:n] - self._q) / dt
                            self._qdot = (1 - a) * self._qdot + a * v
                        self._q, self._t_read = q[:n], now
                ticks += 1
                next_t += period
                delay = next_t - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                else:
                    late += 1
                    if delay < -period:  # fell behind: resynchronise rather than burst
                        next_t = time.perf_counter()
        except Exception as exc:  # noqa: BLE001 - surfaced to the caller by _raise_if_failed
            self._error = _one_line(f"{type(exc).__name__}: {exc}")
            log.error("orca: command stream stopped: %s", self._error)
        finally:
            elapsed = time.perf_counter() - t_start
            self.stream_stats = {"ticks": ticks, "elapsed_s": elapsed,
                                 "rate_hz": ticks / elapsed if elapsed > 0 else 0.0,
                                 "late_ticks": late, "worst_tick_ms": 1e3 * worst,
                                 "failed_reads": failed}

    def _raise_if_failed(self) -> None:
        if self._error is not None:
            raise JacctlError(f"the ORCA hand stopped responding: {self._error}")
        if self._thread is None or not self._thread.is_alive():
            raise JacctlError("the ORCA hand is not open")

    # ------------------------------------------------------------- interface
    def read(self) -> tuple[np.ndarray, np.ndarray]:
        self._raise_if_failed()
        with self._lock:
            return self._q.copy(), self._qdot.copy()

    def command(self, q) -> None:
        q = np.asarray(q, float)
        if q.shape != (len(WRITING_JOINTS),) or not np.all(np.isfinite(q)):
            raise ValueError(f"orca: a command needs {len(WRITING_JOINTS)} finite values, got {q}")
        self._raise_if_failed()
        n = len(WRITING_JOINTS)
        with self._lock:
            self._target[:n] = np.clip(q, self._lo_all[:n], self._hi_all[:n])
            self._last_command = time.perf_counter()

    def summary(self, t, x_ref, x) -> dict:
        """``orca``: the command stream's rate and worst tick, and the command-to-motion
        lag over the last ``TRACE_S`` s of the stream (:func:`.lag.command_lag`)."""
        rows = list(self._trace)
        out = dict(self.stream_stats)
        if rows:
            tt, c, q = (np.array([r[k] for r in rows]) for k in range(3))
            out.update({f"command_to_motion_{k}": v for k, v in command_lag(tt, c, q).items()})
        return {"orca": out}

    def hold(self) -> None:
        """Freeze the target at the command being streamed now (keeps the grip force)."""
        if self._thread is None:
            return
        with self._lock:
            self._target = self._cmd.copy()

    def close(self) -> None:
        """Hold, stream the held command briefly, stop the stream and let go of the port
        with torque on (:func:`_keep_torque`); ``hand.release_on_close`` releases instead."""
        _OPEN.discard(self)
        self._stop_stream()
        orca, self._orca = self._orca, None
        if orca is not None:
            (_release if self.config.release_on_close else _keep_torque)(orca)

    def release(self) -> None:
        """Let go of the pen: orca-core's ``disconnect()``, which disables torque.

        On an open hand it stops the stream first; on a closed one it connects (which
        leaves torque as it is) only to disconnect, as ``jacctl release --hand orca`` does."""
        _OPEN.discard(self)
        self._stop_stream()
        orca, self._orca = self._orca, None
        if orca is None:
            orca = self._load(*self.paths()[:2])
            self._connect(orca)
        _release(orca)

    def _stop_stream(self) -> None:
        if self._thread is not None:
            self.hold()
            if self._thread.is_alive():
                time.sleep(3.0 / self.config.stream_hz)
            self._stop.set()
            self._thread.join(2.0)
            self._thread = None


#: connects tried while a motor does not answer its ping (the port is let go of in between
#: with torque as it was: before, a flaky ping disconnected, which turns torque off and
#: drops a held pen)
CONNECT_ATTEMPTS = 3

#: how much of the stream the command-to-motion lag is fitted over (s)
TRACE_S = 120.0

_OPEN: "weakref.WeakSet[OrcaHand]" = weakref.WeakSet()


@atexit.register
def _close_all() -> None:  # an interpreter that exits with a hand open still holds and closes it
    for hand in list(_OPEN):
        hand.close()
