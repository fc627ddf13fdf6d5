"""The virtual hand's process: plant, bus on a pty, webcam, the files, and their options."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from jacctl import JacctlError, PluginManager, build_config, parse_set

from .bus import Bus, Faults, PtyPort
from .files import bundled_config, write_camera_files, write_hand_files
from .plant import FellBehind, Plant
from .webcam import Webcam


#: the plugins `jacctl run` uses by default, whose gains the connect line carries
#: JPEG over loopback and FFmpeg's decode, added to the render time for sensor.latency (s)
TRANSPORT_S = 0.010
DEFAULT_PLUGINS = {"estimator": ("rls",), "controller": ("damped-pinv",)}


def put_pen_away(hand) -> None:
    """``serve --no-pen``: the hand without its pen, for the first ``jacctl check`` (a check
    moves each joint alone, and with the pen held that moved orca-sim's tip 5 mm in the grip).
    The pen is taken 1 m below the desk, touching nothing and held up against gravity (an
    applied force; the physics steps never clear it), so it stays there;
    the fingers close on the grasp's command with nothing between them."""
    import mujoco

    m, d = hand.model, hand.data
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "pen_free")
    if j < 0:
        raise JacctlError("--no-pen: this hand's scene has no free pen (joint pen_free)")
    body = int(m.jnt_bodyid[j])
    d.xfrc_applied[body, :3] = -m.body_subtreemass[body] * m.opt.gravity  # held up
    pen = m.geom_bodyid == body
    m.geom_contype[pen] = 0
    m.geom_conaffinity[pen] = 0
    d.qpos[int(m.jnt_qposadr[j]) + 2] -= 1.0
    d.qvel[int(m.jnt_dofadr[j]):int(m.jnt_dofadr[j]) + 6] = 0.0
    mujoco.mj_forward(m, d)


def lay_board_square(model) -> float:
    """Lay the desk board square to the hand: its +x, +y along the world's (the printed
    page's frame is the board's, so a task drawn in it then runs where the in-process run
    draws it). The scene turns its board to face the camera (``desk_yaw``, 90 deg on
    orca-sim); the three visual-only marker boxes are moved into the old board's bounding
    box at yaw 0 and keep their spacing. Returns the turn undone (deg)."""
    import mujoco

    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"aruco_desk{k}")
           for k in range(3)]
    if min(ids) < 0:
        return 0.0
    p = model.geom_pos[ids].copy()
    ex = p[1] - p[0]
    yaw = float(np.degrees(np.arctan2(ex[1], ex[0])))
    if abs(yaw) < 1e-6:
        return 0.0
    spacing = float(np.linalg.norm(ex))
    o = np.array([p[:, 0].min(), p[:, 1].min(), p[0, 2]])
    for gid, off in zip(ids, ([0, 0, 0], [spacing, 0, 0], [0, spacing, 0])):
        model.geom_pos[gid] = o + off
        model.geom_quat[gid] = [1.0, 0.0, 0.0, 0.0]
    return yaw


class Server:
    def __init__(self, hand_name, sets, folder: Path, width, height, fps, noise, blur, look,
                 http_port, fault: dict, torque_off: bool, seed: int, window: int = 448,
                 camera_nice: int = 0, delay: float = 0.0, frame_log: bool = False,
                 charuco: bool = False, pivot: bool = False, no_pen: bool = False):
        import sys

        import mujoco

        from jacctl_plugins.aruco.sensor import model_geometry

        sys.setswitchinterval(5e-4)  # the bus thread answers within the SDK's 34 ms
        values = parse_set(sets)
        other = sorted(set(values) - {"hand"})
        if other:
            raise JacctlError(f"jacctl serve takes only --set hand.<field>=...; got {other[0]}.*")
        plugin = PluginManager().get("hand", hand_name)
        cfg = build_config(plugin.factory.Config, dict(values.get("hand", {}), markers=True),
                           "hand")
        self.hand = plugin.factory(cfg)
        self.hand.open(np.random.default_rng(seed))
        self.recommended = plugin.factory.recommended(cfg)
        m = self.hand.model
        core, _ = bundled_config()
        if no_pen:  # before the servos read their first positions
            put_pen_away(self.hand)
        self.plant = Plant(self.hand, core, seed)
        self.bus = Bus(self.plant.servos, Faults(
            silent=fault["silent"], corrupt=fault["corrupt"], truncate=fault["truncate"],
            garble_from=fault["garble_from"], unplug_at=fault["unplug_at"], seed=seed))
        if not torque_off:  # holding the pen, as the last run left it
            self.plant.hold_grasp()
        if pivot:  # the pen turned about its tip for jacctl calibrate tip (pivot.py)
            from .pivot import Pivot

            self.plant.pivot = Pivot(self.hand)
        self.port = PtyPort(self.bus, self.plant.lock)
        self.folder = folder
        write_hand_files(folder, self.plant, self.port.path, core)

        g = model_geometry(m)
        self.geometry = g
        self.board_turned = lay_board_square(m)
        mujoco.mj_forward(m, self.hand.data)  # the boxes' world poses, before any frame
        if look == "collision":  # the collision meshes, made visible, stand in for the hand
            group1 = m.geom_group == 1
            m.geom_rgba[group1] = [0.75, 0.75, 0.78, 1.0]
            groups = [1, 1, 0, 0, 0, 0]
        else:
            groups = g["camera"].get("geomgroup")
        m.vis.quality.offsamples = 0  # no multisampling: 4x costs ~2x per frame on llvmpipe
        self.cam = Webcam(self.plant, g["camera"]["name"], width, height, fps, noise, blur,
                          groups, freeze_at=fault["freeze_at"], slow_at=fault["slow_at"],
                          slow_rate=fault["slow_rate"], seed=seed, window=window,
                          nice=camera_nice, delay=delay, stamp_frames=frame_log,
                          charuco=charuco)
        self.frame_log = frame_log
        try:
            self.cam.start()
        except RuntimeError as exc:
            raise JacctlError(str(exc)) from None
        self.http_port = self.cam.serve(http_port)
        deadline = time.monotonic() + 20.0  # the pipeline's delay, from its first frames
        while len(self.cam.render_s) < 10 and time.monotonic() < deadline:
            time.sleep(0.05)
        render = float(np.median(self.cam.render_s[2:] or [0.05]))
        self.latency = (delay if delay > 0 else render) + TRANSPORT_S
        desk = {d["id"]: d for d in g["desk"]}
        c = [np.mean(desk[i]["corners"], axis=0) for i in sorted(desk)]
        self.spacing = float(np.linalg.norm(c[1] - c[0]))
        self.intrinsics, self.tip = write_camera_files(
            folder, self.cam.K, (width, height), g["pen"]["tip_offset"], g["pen"]["id"],
            g["pen"]["size"])
        self.width, self.height, self.fps = width, height, fps
        self.stop = threading.Event()
        self.port.start()

    def connect_options(self) -> list[str]:
        g = self.geometry
        desk = sorted(d["id"] for d in g["desk"])
        sizes = {d["size"] for d in g["desk"]}
        opts = {
            "hand.port": self.port.path, "hand.folder": str(self.folder),
            "sensor.source": "webcam",
            "sensor.device": self.stream_url,
            "sensor.width": self.width, "sensor.height": self.height,
            "sensor.rate": f"{self.fps:g}", "sensor.latency": f"{self.latency:.3f}",
            "sensor.intrinsics": str(self.intrinsics),
            "sensor.tip_file": str(self.tip), "sensor.dictionary": g["dictionary"],
            "sensor.desk_ids": ",".join(str(i) for i in desk),
            "sensor.pen_id": g["pen"]["id"], "sensor.desk_marker_size": sizes.pop(),
            "sensor.desk_spacing": f"{self.spacing:.6g}",
            "sensor.pen_marker_size": g["pen"]["size"],
        }
        for key, fields in self.recommended.items():  # the simulated hand's tuned gains
            kind = key.split(".")[0]
            if kind in ("estimator", "controller"):
                opts.update({f"{kind}.{f}": f"{v:g}" for f, v in fields.items()
                             if key.split(".")[1] in DEFAULT_PLUGINS[kind]})
        return [f"--set {k}={v}" for k, v in opts.items()]

    @property
    def stream_url(self) -> str:
        return f"http://127.0.0.1:{self.http_port}/stream.mjpg"

    def run(self, max_lag: float) -> None:
        from .bus import _priority

        _priority(-5)  # the physics, after the bus, before the camera (best effort)
        try:
            self.plant.run(self.stop, max_lag)
        except FellBehind as exc:
            raise JacctlError(str(exc)) from None

    def close(self) -> None:
        self.stop.set()
        self.cam.close()
        if self.frame_log:
            self.cam.write_log(self.folder / "frames.csv")
        self.port.close()
