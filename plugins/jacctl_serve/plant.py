"""The virtual ORCA's body: orca-sim's MuJoCo hand, its 17 servos, real-time stepping.

Joint and motor (one per joint, orca-core's ``config.yaml`` model):

* hardware joint angle (deg) from the simulator's: ``q_hw = degrees(q_sim - qpos0)``
  (orca-sim's joints have a nonzero ``ref``; the hardware's zero is the reference pose);
* the hardstops are the simulator's joint range, and the ``joint_roms`` of the
  ``config.yaml`` :mod:`.files` writes are that range in hardware degrees, so a
  calibration that drives each joint onto its stops finds them;
* motor shaft angle (rad), through a tendon of ``ratio`` motor rad per joint degree (the
  bundled model's ``joint_motor_travel_v21`` over its ROM span) and the motor's encoder
  offset ``m_lo`` (its reading at the lower stop; a real hand's are arbitrary)::

      m = m_lo + ratio * (q_hw - lo)          (joint_to_motor_map > 0)
      m = m_lo + ratio * (hi - q_hw)          (< 0: an inverted motor)

  which is orca-core's own joint <-> motor map inverted, so its calibration
  ``(motor_limits, joint_to_motor_ratios)`` is ``([m_lo, m_lo + ratio (hi - lo)], ratio)``.

Servo (one MuJoCo position actuator per joint): torque on drives the joint to the goal
position's joint angle with the scene's servo (its ``kp``, and its force range scaled by
Goal Current / 300 mA in current-based position mode: 300 mA is orca-core's default);
torque off zeroes the actuator's gain and bias (the finger goes limp, the pen may fall).
A non-zero Profile Velocity ramps the goal at that motor speed. Present position,
velocity (0.229 rpm) and current (mA, the actuator force on the same 300 mA scale) are
computed from the state when a read is answered.

With ``pivot`` set (``serve --pivot``, :mod:`.pivot`) the physics stops and the pen alone
is posed about its tip, for `jacctl calibrate tip`.

Time: :meth:`Plant.run` steps the physics against the wall clock (``mj_step`` releases
the GIL; the bus and the camera run beside it) and stops with one line when it falls
more than ``max_lag`` s behind (:class:`FellBehind`).
"""

from __future__ import annotations

import math
import threading
import time

import mujoco
import numpy as np

from .servo import Servo

#: orca-core v2 joint -> orca-sim joint (v1 names; v2 thumb_cmc is v1 thumb_mcp, v2
#: thumb_mcp is v1 thumb_pip)
SIM = {
    "wrist": "right_wrist", "thumb_cmc": "right_thumb_mcp", "thumb_abd": "right_thumb_abd",
    "thumb_mcp": "right_thumb_pip", "thumb_dip": "right_thumb_dip",
    **{f"{f}_{k}": f"right_{f}_{k}" for f in ("index", "middle", "ring", "pinky")
       for k in ("abd", "mcp", "pip")},
}
POS_SCALE = 2 * math.pi / 4096          # rad per position tick
VEL_SCALE = 0.229 * 2 * math.pi / 60    # rad/s per velocity unit
CURRENT_REF_MA = 300.0                  # the scene's force range at this Goal Current
WRIST_MODEL = 1080                      # XC430-T240BB (no current control)


class FellBehind(RuntimeError):
    """The simulation could not keep up with the wall clock."""


class Motor:
    """One joint's motor: its mapping and its actuator."""

    def __init__(self, joint, motor_id, inverted, lo, hi, ratio, m_lo, act, qadr, dadr, q0):
        self.joint, self.id, self.inverted = joint, motor_id, inverted
        self.lo, self.hi, self.ratio, self.m_lo = lo, hi, ratio, m_lo
        self.act, self.qadr, self.dadr, self.q0 = act, qadr, dadr, q0
        self.goal_q: float | None = None  # joint target (sim rad) of the goal position
        self.ramp_q: float | None = None  # the profile's moving target

    def motor_of(self, q_sim: float) -> float:
        d = math.degrees(q_sim - self.q0)
        return self.m_lo + self.ratio * ((self.hi - d) if self.inverted else (d - self.lo))

    def sim_of(self, m: float) -> float:
        d = (m - self.m_lo) / self.ratio
        return math.radians((self.hi - d) if self.inverted else (self.lo + d)) + self.q0

    @property
    def m_hi(self) -> float:
        return self.m_lo + self.ratio * (self.hi - self.lo)


class Plant:
    """The orca-sim hand opened in its pen grasp, with 17 servos on its actuators."""

    def __init__(self, hand, core_config: dict, seed: int = 0):
        self.hand, self.model, self.data = hand, hand.model, hand.data
        m = self.model
        self.lock = threading.RLock()
        rng = np.random.default_rng(seed)
        roms, travel = core_config["joint_roms"], core_config.get("joint_motor_travel_v21", {})
        self.motors: dict[int, Motor] = {}
        for joint, mid in core_config["joint_to_motor_map"].items():
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, SIM[joint])
            a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, SIM[joint] + "_actuator")
            q0 = float(m.qpos0[m.jnt_qposadr[j]])
            lo, hi = (math.degrees(v - q0) for v in m.jnt_range[j])
            span_core = float(roms[joint][1]) - float(roms[joint][0])
            ratio = math.radians(float(travel.get(joint, span_core))) / span_core
            m_lo = float(rng.uniform(-3.0, 3.0))  # an arbitrary encoder position
            self.motors[abs(int(mid))] = Motor(joint, abs(int(mid)), int(mid) < 0, lo, hi,
                                               ratio, m_lo, a, int(m.jnt_qposadr[j]),
                                               int(m.jnt_dofadr[j]), q0)
        self.gain = m.actuator_gainprm[:, 0].copy()
        self.bias = m.actuator_biasprm[:, :3].copy()
        self.force = m.actuator_forcerange.copy()
        self.servos = [Servo(i, WRIST_MODEL if self.motors[i].joint == "wrist" else 1220,
                             on_write=self._written, refresh=self._refresh)
                       for i in sorted(self.motors)]
        for s in self.servos:  # power on: torque off, goal = where the motor is
            s.table[116:120] = self._ticks(self.motors[s.id].motor_of(self._q(s.id)))
            self._apply(s)
        self.stats = dict(steps=0, behind_max_s=0.0, step_s=0.0)
        self.t_wall0 = self.t_wall_end = None
        self.pivot = None  # a pivot.Pivot: the pen posed about its tip instead of physics

    # ------------------------------------------------------------ mapping
    def _q(self, mid: int) -> float:
        return float(self.data.qpos[self.motors[mid].qadr])

    @staticmethod
    def _ticks(m: float) -> bytes:
        return (int(round(m / POS_SCALE)) & 0xFFFFFFFF).to_bytes(4, "little")

    def calibration(self) -> tuple[dict, dict]:
        """What orca-core's calibration measures on this hand: motor limits, ratios."""
        limits = {i: [mo.m_lo, mo.m_hi] for i, mo in self.motors.items()}
        return limits, {i: mo.ratio for i, mo in self.motors.items()}

    def roms(self) -> dict[str, list[float]]:
        """The hardstops in hardware degrees (the config's ``joint_roms``)."""
        return {mo.joint: [round(mo.lo, 4), round(mo.hi, 4)] for mo in self.motors.values()}

    def joint_deg(self) -> dict[str, float]:
        return {mo.joint: math.degrees(self._q(i) - mo.q0) for i, mo in self.motors.items()}

    def joint_deg_of_sim(self, q_sim: dict[str, float]) -> dict[str, float]:
        """Hardware degrees of simulator joint angles given by orca-core joint name."""
        by_joint = {mo.joint: mo for mo in self.motors.values()}
        return {j: math.degrees(v - by_joint[j].q0) for j, v in q_sim.items()}

    def hold_grasp(self) -> None:
        """Torque on in current-based position mode (orca-core's), each goal the grasp's
        command: the state a run leaves a hand in (the squeeze is in the command)."""
        for s in self.servos:
            mo = self.motors[s.id]
            s.table[116:120] = self._ticks(mo.motor_of(float(self.data.ctrl[mo.act])))
            s.table[11] = 5
            s.table[64] = 1
            self._apply(s)

    # -------------------------------------------------------------- servo
    def _written(self, s: Servo, addr: int, n: int) -> None:
        if addr < 121 and addr + n > 64:  # torque, current, profile, goal position
            self._apply(s)

    def _apply(self, s: Servo) -> None:
        mo, m = self.motors[s.id], self.model
        a = mo.act
        mo.goal_q = mo.sim_of(s.get(116, 4) * POS_SCALE)
        if not s.torque:
            m.actuator_gainprm[a, 0] = 0.0
            m.actuator_biasprm[a, :3] = 0.0
            mo.ramp_q = None
            return
        m.actuator_gainprm[a, 0] = self.gain[a]
        m.actuator_biasprm[a, :3] = self.bias[a]
        scale = 1.0
        if s.table[11] == 5 and s.get(0, 2) != WRIST_MODEL:  # current-based position
            scale = min(max(s.get(102, 2), 0), s.get(38, 2)) / CURRENT_REF_MA
        m.actuator_forcerange[a] = self.force[a] * scale
        if mo.ramp_q is None:
            mo.ramp_q = self._q(s.id)
        if s.get(112, 4) <= 0:
            mo.ramp_q = mo.goal_q
        self._ctrl(mo)

    def _ctrl(self, mo: Motor) -> None:
        lo, hi = self.model.actuator_ctrlrange[mo.act]
        self.data.ctrl[mo.act] = min(max(mo.ramp_q, lo), hi)

    def _profile(self, dt: float) -> None:
        """Move the profiled targets toward their goals (Profile Velocity, motor speed)."""
        for s in self.servos:
            v = s.get(112, 4)
            mo = self.motors[s.id]
            if v > 0 and s.torque and mo.ramp_q is not None and mo.ramp_q != mo.goal_q:
                step = math.radians(v * VEL_SCALE / mo.ratio) * dt  # joint rad per step
                mo.ramp_q += min(max(mo.goal_q - mo.ramp_q, -step), step)
                self._ctrl(mo)

    def _refresh(self, s: Servo) -> None:
        """Present values from the state (called under the lock by the bus)."""
        mo, d = self.motors[s.id], self.data
        q, qd = float(d.qpos[mo.qadr]), float(d.qvel[mo.dadr])
        pos = mo.motor_of(q)
        vel = (-1 if mo.inverted else 1) * math.degrees(qd) * mo.ratio  # motor rad/s
        f = float(d.actuator_force[mo.act])
        cur = f / max(self.force[mo.act][1], 1e-9) * CURRENT_REF_MA
        vunits = int(round(vel / VEL_SCALE))
        t = s.table
        t[132:136] = self._ticks(pos)
        t[128:132] = (vunits & 0xFFFFFFFF).to_bytes(4, "little")
        t[126:128] = (int(round(cur)) & 0xFFFF).to_bytes(2, "little")
        t[124:126] = (int(round(cur / CURRENT_REF_MA * 300)) & 0xFFFF).to_bytes(2, "little")
        t[122] = int(abs(vunits) > s.get(24, 4))
        t[120:122] = (int(d.time * 1e3) % 32768).to_bytes(2, "little")

    # --------------------------------------------------------------- time
    def run(self, stop: threading.Event, max_lag: float, chunk: int = 2) -> None:
        """Step in real time until ``stop``; raise :class:`FellBehind` past ``max_lag``."""
        m, d = self.model, self.data
        dt = m.opt.timestep
        t_sim0 = float(d.time)
        self.t_wall0 = time.monotonic()
        self.t_sim0 = t_sim0
        try:
            self._loop(stop, max_lag, dt, t_sim0, chunk)
        finally:
            self.t_wall_end = time.monotonic()  # the factor is the physics', not the exit's

    def _loop(self, stop, max_lag, dt, t_sim0, chunk) -> None:
        m, d = self.model, self.data
        while not stop.is_set():
            target = t_sim0 + (time.monotonic() - self.t_wall0)
            behind = target - float(d.time)
            self.stats["behind_max_s"] = max(self.stats["behind_max_s"], behind)
            if behind > max_lag:
                raise FellBehind(f"the simulation fell {behind:.2f} s behind real time "
                                 f"(bound {max_lag:g} s, real-time factor "
                                 f"{self.rtf():.2f})")
            n = int(behind / dt)
            if n <= 0:
                time.sleep(min(dt * chunk, -behind + dt))
                continue
            n = min(n, 5)  # the bus waits for the lock: keep each hold short
            t0 = time.perf_counter()
            with self.lock:
                if self.pivot is not None:  # serve --pivot: the pen posed, time goes on
                    d.time += dt * n
                    self.pivot.apply(m, d, float(d.time) - t_sim0)
                else:
                    self._profile(dt * n)
                    mujoco.mj_step(m, d, nstep=n)
            self.stats["step_s"] += time.perf_counter() - t0
            self.stats["steps"] += n

    def rtf(self) -> float:
        """Simulated over wall seconds since the start (1.0 while it keeps up)."""
        if self.t_wall0 is None:
            return 0.0
        wall = (self.t_wall_end or time.monotonic()) - self.t_wall0
        return (float(self.data.time) - self.t_sim0) / wall if wall > 0 else 0.0

    def capacity(self) -> float:
        """Simulated seconds per wall second spent in ``mj_step`` (the headroom)."""
        s = self.stats
        return s["steps"] * self.model.opt.timestep / s["step_s"] if s["step_s"] else 0.0
