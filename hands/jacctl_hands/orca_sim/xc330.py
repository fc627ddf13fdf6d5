"""Actuator profile ``xc330`` of orca-sim: the ORCA hand's Dynamixel XC330-M288 finger
servos, pulling tendons, as the joints feel them (``--set hand.actuator=xc330``).

Each finger joint j is driven by one servo through a tendon on a spool. G_j, the servo's
rotation per joint rotation, comes from orca-core's own model config (the installed
``orca_core/models/v2/orcahand-right/config.yaml``): the servo travel between the joint's
hardstops (``joint_motor_travel_v21``, deg) over the joint's range (``joint_roms``, deg);
G is 0.71 (index abduction) .. 1.14 (ring MCP). A servo quantity x_s becomes, at the joint:
angle x_s / G, speed x_s / G, torque x_s G, stiffness and damping x_s G^2, inertia x_s G^2.

The servo (XC330-M288-T datasheet, ROBOTIS e-manual, 5.0 V):

* stall torque 0.93 N m, no-load speed 81 rev/min (8.48 rad/s); the motor's torque-speed
  line tau = tau_stall u - (tau_stall / w0) w (u the PWM duty, -1..1) is MuJoCo's: a
  position actuator (gainprm/biasprm) whose force is clipped to +-tau_stall (forcerange)
  and the back-EMF term as joint damping b = tau_stall / w0 = 0.110 N m s/rad (damping
  is not clipped, so the joint's speed is w0 / G at most, the datasheet's unloaded speed);
* the firmware's position loop in position mode is u = K_PP e / 885 with
  K_PP = 1100 / 128 (the control table's default Position P Gain 1100; 885 the PWM
  limit), e in encoder pulses (4096 per turn): a stiffness
  K = K_PP / 885 * tau_stall * 4096 / (2 pi) = 5.89 N m/rad at the servo. The default
  Position D Gain (500) is left out: its time base is not published (the lag comes from
  the back-EMF damping: tau = b / K = 19 ms at the joint for any G);
* rotor and gear inertia, Coulomb and viscous friction at the output: BAM's identified
  XL330-M288-T (the same 288:1 gear train; Duclusaud et al., "Extended Friction Models for
  the Physics Simulation of Servo Actuators", arXiv 2410.08650, model m1, parameters as
  published with the ``better-actuator-models`` package, 1.0.2 ``bam/params/xl330/m1.json``,
  rounded): armature 0.0018 kg m^2,
  Coulomb friction 0.0128 N m (joint frictionloss), viscous 0.0037 N m s/rad (added to
  the joint damping). BAM's code is not used; its m2-m6 load-dependent friction is not
  modelled;
* the motor's electrical time constant (L / R, well under a millisecond) is below the
  2 ms physics step: no dyntype filter.

The command path (:class:`jacctl_hands.mujoco.actuators.CommandPath`):

* encoder: 12 bit, 4096 pulses per turn: setpoint and position reading in steps of
  2 pi / 4096 / G at the joint (the velocity reading is not quantized: jacctl's ORCA driver
  differentiates and low-pass filters the positions rather than reading the servo's
  velocity register);
* backlash 0.25 deg at the servo horn (ROBOTIS' figure for its X-series metal gears),
  0.25 deg / G at the joint, as a play between the servo's setpoint and the joint;
* bus delay: one Dynamixel Protocol 2.0 sync write of the 17 goal positions
  (14 + 5 x 17 = 99 bytes, 10 bits each at orca-core's 1 Mbaud: 0.99 ms), a USB 2.0
  high-speed microframe to the adapter (0.125 ms), and the firmware's next control tick
  (ROBOTIS: "much faster than 1 kHz", so at most 1 ms): 2.1 ms, one 2 ms physics step.

Not modelled: the wrist (an XC430, kept at the model's own servo), orca-core's default
current-based position mode with its 300 mA current limit (about 0.16 N m at the servo;
the profile uses the datasheet's stall torque), tendon stretch and friction, and the
hardware's own servo (orca-core names it XC330-T288-T, the 12 V version; the issue and the
paper name the M288).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import mujoco
import numpy as np

from jacctl import JacctlError

from ..mujoco.actuators import Profile, ServoPath

STALL_TORQUE = 0.93                       # N m at 5.0 V (datasheet)
NO_LOAD_SPEED = 81.0 * 2 * np.pi / 60     # rad/s at 5.0 V (datasheet)
PULSES = 4096                             # encoder pulses per turn (datasheet)
P_GAIN_TABLE = 1100                       # Position P Gain, control table default
PWM_LIMIT = 885                           # PWM Limit, control table default (= 100 %)
BACKLASH_DEG = 0.25                       # at the horn (ROBOTIS, X-series metal gears)
ARMATURE = 0.0018                         # kg m^2 at the output (BAM, XL330-M288-T, m1)
COULOMB = 0.0128                          # N m (BAM m1)
VISCOUS = 0.0037                          # N m s/rad (BAM m1)
BAUD = 1_000_000                          # orca-core's first Dynamixel baud rate
MOTORS = 17                               # servos on the ORCA hand's bus
USB_FRAME = 125e-6                        # USB 2.0 high-speed microframe (s)
CONTROL_TICK = 1e-3                       # bound on the firmware's control period (s)

#: servo stiffness of the position loop (N m/rad at the horn)
STIFFNESS = P_GAIN_TABLE / 128 / PWM_LIMIT * STALL_TORQUE * PULSES / (2 * np.pi)
#: back-EMF damping of the torque-speed line (N m s/rad at the horn)
EMF_DAMPING = STALL_TORQUE / NO_LOAD_SPEED


def bus_delay(motors: int = MOTORS, baud: float = BAUD) -> float:
    """Command to motor (s): one Protocol 2.0 sync write of ``motors`` 4-byte goal
    positions (header 4, id 1, length 2, instruction 1, address 2, size 2, CRC 2, then
    id + 4 data bytes per motor; 10 bits a byte), a USB microframe, one control tick."""
    nbytes = 14 + 5 * motors
    return nbytes * 10 / baud + USB_FRAME + CONTROL_TICK


#: orca-sim (orca-core v1 names, ``right_`` prefix) joint -> orca-core v2 joint
V2_JOINT = {"right_thumb_mcp": "thumb_cmc", "right_thumb_abd": "thumb_abd",
            "right_thumb_pip": "thumb_mcp", "right_thumb_dip": "thumb_dip",
            **{f"right_{f}_{j}": f"{f}_{j}" for f in ("index", "middle", "ring", "pinky")
               for j in ("abd", "mcp", "pip")}}


def ratios() -> dict[str, float]:
    """G per orca-core v2 joint (servo deg per joint deg) from orca-core's model config."""
    import yaml

    spec = importlib.util.find_spec("orca_core")
    if spec is None or not spec.submodule_search_locations:
        raise JacctlError("hand.actuator=xc330 needs orca-core's model config (the tendon "
                          "ratios): pip install 'jacctl[orca]'")
    path = (Path(list(spec.submodule_search_locations)[0]) / "models" / "v2"
            / "orcahand-right" / "config.yaml")
    try:
        cfg = yaml.safe_load(path.read_text())
        travel, roms = cfg["joint_motor_travel_v21"], cfg["joint_roms"]
        return {j: float(travel[j]) / float(roms[j][1] - roms[j][0]) for j in travel}
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise JacctlError(f"orca-core's model config {path} has no tendon data ({exc})") \
            from None


def _actuator_ratio(joint_name: str, G: dict) -> float | None:
    v2 = V2_JOINT.get(joint_name)
    return None if v2 is None else G.get(v2)


def apply(spec: mujoco.MjSpec) -> None:
    """The servo's MuJoCo side (module doc) on every finger actuator of ``spec``."""
    G = ratios()
    for a in spec.actuators:
        j = spec.joint(a.target)
        g = None if j is None else _actuator_ratio(a.target, G)
        if g is None:
            continue                           # the wrist (XC430): the model's own
        k = STIFFNESS * g * g
        a.gainprm[0] = k
        a.biasprm[0], a.biasprm[1], a.biasprm[2] = 0.0, -k, 0.0
        a.forcerange = np.array([-STALL_TORQUE * g, STALL_TORQUE * g])
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.damping = np.array([(EMF_DAMPING + VISCOUS) * g * g, 0.0, 0.0])
        j.armature = ARMATURE * g * g
        j.frictionloss = COULOMB * g


def path(m: mujoco.MjModel, ids) -> ServoPath:
    """The command path of the controlled actuators ``ids`` (module doc)."""
    G = ratios()
    g = []
    for a in ids:
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.actuator_trnid[a, 0]))
        r = _actuator_ratio(name, G)
        if r is None:
            raise JacctlError(f"hand.actuator=xc330: joint {name!r} has no XC330 servo")
        g.append(r)
    g = np.array(g)
    return ServoPath(delay=bus_delay(), step=2 * np.pi / PULSES / g,
                     backlash=np.radians(BACKLASH_DEG) / g)


PROFILE = Profile("xc330", "Dynamixel XC330-M288 finger servos through the ORCA tendons",
                  apply, path)
