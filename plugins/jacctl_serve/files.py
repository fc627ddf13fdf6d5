"""The files a session on the virtual hand uses, as a person would make them for a real one.

In the serve folder: ``config.yaml`` (the bundled orca-core model with the port, the motor
family and baud rate pinned and ``joint_roms`` set to the virtual hand's hardstops),
``calibration.yaml`` (written by orca-core's own ``persist_calibration`` with what its
calibration routine measures on this hand: :meth:`Plant.calibration`), ``grips.json``
(the pen grasp of orca-sim's grasp file, in hardware degrees), ``intrinsics.json`` (what
``jacctl calibrate camera`` writes, for the desk camera's lens at the stream's size) and
``tip.json`` (what ``jacctl calibrate tip`` writes: the tip in the pen-marker frame).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

BAUD = 1_000_000


def bundled_config(model: str = "orcahand-right") -> tuple[dict, Path]:
    import orca_core
    from orca_core.utils.utils import read_yaml

    path = Path(os.path.dirname(orca_core.__file__)) / "models" / "v2" / model / "config.yaml"
    return read_yaml(str(path)), path


def write_hand_files(folder: Path, plant, port: str, core: dict) -> None:
    """config.yaml, calibration.yaml and grips.json for the plant on ``port``."""
    from orca_core.calibration import CalibrationResult
    from orca_core.maintenance.calibration_routine import persist_calibration

    cfg = dict(core, port=port, motor_type="dynamixel", baudrate=BAUD,
               joint_roms=plant.roms(), hardware_version=2)
    _write_yaml(folder / "config.yaml", cfg)
    limits, ratios = plant.calibration()
    cal = folder / "calibration.yaml"
    if cal.exists():
        cal.unlink()
    persist_calibration(str(cal), result=CalibrationResult(
        motor_limits_dict=limits, joint_to_motor_ratios_dict=ratios, calibrated=True,
        wrist_calibrated=True), include_encoder=False)
    (folder / "grips.json").write_text(json.dumps(grips(plant), indent=1) + "\n")


def _write_yaml(path: Path, doc: dict) -> None:
    from orca_core.utils.utils import write_yaml_atomic

    write_yaml_atomic(str(path), doc)


def grips(plant) -> dict:
    """The grasp's commands (all 17 joints: the squeeze is in the command, not the pose)
    and its excitation poses, in hardware degrees by orca-core joint name."""
    from jacctl_hands.orca import WRITING_JOINTS

    from .plant import SIM

    import mujoco

    m, d = plant.model, plant.data
    ctrl = {}
    for joint, sim in SIM.items():
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, sim + "_actuator")
        ctrl[joint] = float(d.ctrl[a])
    q_grip = plant.joint_deg_of_sim(ctrl)
    g = plant.hand.grasp
    names = [n.removesuffix("_actuator") for n in g.controlled]
    inv = {v: k for k, v in SIM.items()}
    poses = []
    for row in np.asarray(g.grip_poses, float):
        sim = {inv[n]: float(v) for n, v in zip(names, row)}
        deg = plant.joint_deg_of_sim(sim)
        poses.append({j: round(deg[j], 4) for j in WRITING_JOINTS})
    return {"units": "deg", "q_grip": {j: round(v, 4) for j, v in q_grip.items()},
            "grip_poses": poses,
            "source": "jacctl serve: orca-sim's pen grasp (grasp.json), hardware degrees"}


def write_camera_files(folder: Path, K, size, tip_offset, pen_id: int,
                       pen_size: float) -> tuple[Path, Path]:
    from jacctl_plugins.aruco.camera import save_intrinsics

    intr, tip = folder / "intrinsics.json", folder / "tip.json"
    save_intrinsics(intr, K, np.zeros(5), size, rms=None,
                    source="jacctl serve: the desk camera's lens (fovy), no distortion")
    tip.write_text(json.dumps({"tip_offset": [float(v) for v in tip_offset],
                               "residual_mm": 0.0, "poses": 0, "pen_id": pen_id,
                               "pen_size": pen_size,
                               "source": "jacctl serve: the scene's pen marker"}, indent=2)
                   + "\n")
    return intr, tip
