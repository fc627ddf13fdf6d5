"""The parts of a writing scene every MuJoCo hand shares, built on an ``MjSpec``.

A writing scene is a hand model mounted in a writing pose, a free pen with the sites
``pen_tip`` (writing end, local -z) and ``pen_top``, a desk whose top carries a site
``paper``, contact settings that hold a tripod grip, and a keyframe ``grasp``. The
described hands (:mod:`jacctl_hands.grasping.scene`) and the Shadow Hand
(:mod:`jacctl_hands.shadow.scene`) assemble theirs from these pieces.

Scene keys (a description's ``[scene]``/``[pen]``/``[mount]`` and a grasp file's
``scene``), with their units, are :data:`SCENE_KEYS`; :data:`DEFAULT_SCENE` holds the
defaults of a described hand.
"""

from __future__ import annotations

import mujoco
import numpy as np

from jacctl import JacctlError

#: scene key -> (default, what it is, with its unit)
SCENE_KEYS = {
    "mount_pos": ([0.0, 0.0, 0.0], "position of the hand's root bodies (m, world)"),
    "mount_quat": ([1.0, 0.0, 0.0, 0.0], "orientation of the hand's root bodies (w, x, y, z)"),
    "pen_radius": (0.006, "pen radius (m)"),
    "pen_length": (0.13, "pen length, tip to top (m)"),
    "pen_mass": (0.01, "pen mass (kg)"),
    "tip_offset": (0.08, "tip distance from the grip point along the pen axis (m)"),
    "desk_gap": (0.006, "air between the keyframe tip and the desk top (m)"),
    "desk_top": (0.0, "height of the desk top (m, world)"),
    "friction": ([1.5, 0.01, 0.01], "pen friction: sliding, torsional, rolling (1, m, m)"),
    "condim": (6, "contact dimensionality of the pen (1, 3, 4 or 6)"),
    "kp_scale": (10.0, "position servo stiffness x this, damping x its square root, in "
                       "the stiff actuator profile (1)"),
    "actuator": ("stiff", "actuator profile: stiff (kp x kp_scale), asset (the model's own "
                          "servos) or one the hand adds (jacctl_hands.mujoco.actuators)"),
    "impratio": (10.0, "frictional-to-normal impedance ratio (1)"),
    "noslip_iterations": (5, "noslip solver iterations (1)"),
    "timestep": (0.002, "physics time step (s)"),
    "self_collision": (False, "hand geoms also touch each other and the desk, not only "
                              "the pen"),
}
#: defaults of a described hand's scene; a grasp file's ``scene`` overrides them (no
#: ``actuator``: a scene without one is ``stiff``, so the stiff grasp files stay as they were)
DEFAULT_SCENE = {k: v for k, (v, _) in SCENE_KEYS.items() if k != "actuator"}
#: names the scene adds; a hand model must not use them (remove or rename its own)
SCENE_NAMES = ("pen", "pen_free", "pen_tip", "pen_top", "desk", "paper", "grasp")
#: geom priority of the pen: a contact of the pen takes the pen's friction, condim and
#: solver settings, not the larger of its and the finger's (MuJoCo's rule for geoms of equal
#: priority), so ``hand.pen_friction`` below the fingertips' friction acts (before, a pen
#: of 0.4-1.0 met Wuji's and orca-sim's pads at their 1.0). The shipped pens' (1.5, 0.01,
#: 0.01, condim 6, default solver) are at least every finger's: their contacts are as before
PEN_PRIORITY = 1


def check_keys(kind: str, given: dict, known) -> None:
    """One line naming the known keys when ``given`` has others (a typo does nothing
    otherwise)."""
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise JacctlError(f"{kind}: unknown keys {unknown}; known: {sorted(known)}")


def set_contact_options(spec: mujoco.MjSpec, sc: dict) -> None:
    """Euler steps of ``timestep``, elliptic cones, ``impratio`` and noslip: the
    settings under which a tripod holds a pen (see shared/NOTES.md)."""
    opt = spec.option
    opt.timestep = float(sc["timestep"])
    opt.integrator = int(mujoco.mjtIntegrator.mjINT_EULER)
    opt.cone = int(mujoco.mjtCone.mjCONE_ELLIPTIC)
    opt.impratio = float(sc["impratio"])
    opt.noslip_iterations = int(sc["noslip_iterations"])


def add_pen_sites(pen: mujoco.MjsBody, length: float, grip: float | None = None) -> None:
    """Sites ``pen_tip`` (local -z end) and ``pen_top`` on a pen body along local z;
    ``grip`` adds ``pen_grip`` that far from the tip."""
    pen.add_site(name="pen_tip", pos=[0, 0, -length / 2], size=[0.002, 0, 0], rgba=[1, 0, 0, 1])
    pen.add_site(name="pen_top", pos=[0, 0, length / 2], size=[0.002, 0, 0], rgba=[0, 1, 0, 1])
    if grip is not None:
        pen.add_site(name="pen_grip", pos=[0, 0, -length / 2 + grip], size=[0.001, 0, 0],
                     rgba=[0, 0, 1, 0.3])


def add_desk(spec: mujoco.MjSpec, top: float, friction=None) -> None:
    """A 60 x 60 cm desk whose top is at height ``top``, with the site ``paper``."""
    desk = spec.worldbody.add_body(name="desk", pos=[0, 0, top])
    kw = {} if friction is None else {"friction": np.asarray(friction, float)}
    desk.add_geom(name="desk", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.3, 0.01],
                  pos=[0, 0, -0.01], rgba=[0.55, 0.45, 0.35, 1], condim=3, **kw)
    desk.add_site(name="paper", pos=[0, 0, 0], size=[0.001, 0, 0])


def stiffen_servos(spec: mujoco.MjSpec, scale, damp: bool = True) -> None:
    """Position servos (affine bias, positive gain) stiffer: kp x ``scale(actuator)``,
    and with ``damp`` kv x its square root."""
    for a in spec.actuators:
        if int(a.biastype) == int(mujoco.mjtBias.mjBIAS_AFFINE) and a.gainprm[0] > 0:
            k = scale(a)
            a.gainprm[0] *= k
            a.biasprm[1] *= k
            if damp:
                a.biasprm[2] *= np.sqrt(k)


def add_keyframe(spec: mujoco.MjSpec, keyframe) -> None:
    """The keyframe ``grasp`` from ``(qpos, ctrl)`` (nothing if ``keyframe`` is None)."""
    if keyframe is not None:
        spec.add_key(name="grasp", qpos=list(keyframe[0]), ctrl=list(keyframe[1]))


def pen_free_qpos(center, axis_tip) -> np.ndarray:
    """Free-joint qpos (position, quaternion) of a pen centred at ``center`` whose local
    -z (the tip direction) is ``axis_tip``."""
    from ..rotations import cross3, quat_from_mat

    z = -np.asarray(axis_tip, float) / np.linalg.norm(axis_tip)
    x = cross3([0.0, 1.0, 0.0], z)
    if np.linalg.norm(x) < 1e-6:
        x = cross3([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.concatenate([center, quat_from_mat(np.stack([x, cross3(z, x), z], 1))])


def add_paper(spec: mujoco.MjSpec, tip, stiffness: float = 30.0, friction: float = 0.1) -> None:
    """A compliant sheet under the tip, like the paper's bulged paper (Sec. III-A): a soft
    contact (a spring of ``stiffness`` N/m) absorbs the uncontrolled height drift.

    The sheet is a mocap body ``paper`` kept 2 cm below the tip ``tip`` (world, the
    keyframe's) through grip and excitation and brought up against the tip when tracking
    starts (``MujocoHand.on_phase``), as a person, or the paper's arm, sets the pen down
    after the excitation. Its friction (``friction``, sliding), not the pen's grip
    friction, acts at the tip: its geom priority is above the pen's."""
    body = spec.worldbody.add_body(name="paper", mocap=True,
                                   pos=[float(tip[0]), float(tip[1]), float(tip[2]) - 0.02])
    g = body.add_geom(name="paper", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.06, 0.06, 0.0005],
                      pos=[0, 0, -0.0005], rgba=[0.97, 0.97, 0.94, 1], condim=3,
                      friction=[friction, 0.005, 0.0001])
    g.solref = [-stiffness, -2.0 * np.sqrt(stiffness * 0.01)]
    g.priority = PEN_PRIORITY + 1
