"""``jacctl replay RUN_DIR --video FILE.mp4`` and ``jacctl doctor``."""

from __future__ import annotations

import glob
import importlib.metadata
import os
import platform
import sys
from pathlib import Path

import click
import numpy as np

from jacctl import JacctlError


@click.command()
@click.argument("run_dir", type=click.Path(exists=True, file_okay=False))
@click.option("--video", required=True, type=click.Path(dir_okay=False),
              help="the mp4 to write (H.264)")
@click.option("--fps", type=float, default=30.0, show_default=True,
              help="frames per simulated second")
@click.option("--size", default="640x480", show_default=True, metavar="WxH")
def replay(run_dir, video, fps, size):
    """Render a run folder's logged states (state.csv) to a video of the hand writing."""
    import mujoco

    import jacctl
    from jacctl import load_steps

    from .scene import Overlay
    from .state import FILE, load_state
    from .video import Encoder, Painter, VideoRecorder

    run_dir = Path(run_dir)
    if not (run_dir / "config.toml").exists() or not (run_dir / FILE).exists():
        raise JacctlError(f"{run_dir} has no config.toml and {FILE}: replay needs a folder "
                          f"written by `jacctl run` with a MuJoCo hand")
    rec = VideoRecorder(video, fps, size)  # checks the options
    p = jacctl.plan(file=run_dir / "config.toml")
    pm = jacctl.PluginManager()
    hand = pm.get("hand", p.names["hand"]).factory(p.configs["hand"])
    task = pm.get("task", p.names["task"]).factory(p.configs["task"])
    if p.names.get("arm") and task.needs_arm():  # as the loop did: the arm's mount joints
        arm = pm.get("arm", p.names["arm"]).factory(p.configs["arm"])
        if hasattr(arm, "attach"):
            arm.attach(hand)
    hand.open(np.random.default_rng(p.run.seed))  # builds the scene; no physics is run
    model, data = getattr(hand, "model", None), getattr(hand, "data", None)
    if model is None or data is None:
        raise JacctlError(f"hand {p.names['hand']!r} has no MuJoCo model: nothing to render")
    try:
        t, qpos, mpos, mquat = load_state(run_dir, model.nq, model.nmocap)
    except ValueError as exc:
        raise JacctlError(str(exc)) from None
    if len(t) == 0:
        raise JacctlError(f"{run_dir / FILE} has no complete row")
    steps = load_steps(run_dir)
    n = min(len(t), len(steps["t"]))
    track = steps["phase"][:n] == 2
    ref = np.column_stack([steps[f"x_ref_{a}"][:n] for a in "xyz"])
    true = np.column_stack([steps[f"x_true_{a}"][:n] for a in "xyz"])

    def pose(i):
        data.qpos[:] = qpos[i]
        data.mocap_pos[:], data.mocap_quat[:] = mpos[i], mquat[i]
        mujoco.mj_forward(model, data)

    pose(0)
    tip = hand.true_tip() if hasattr(hand, "true_tip") else None
    painter = Painter(model, data, rec.size, tip)
    enc = Encoder(video, rec.size, rec.fps)
    overlay = Overlay()
    try:
        frames = int(np.floor((t[n - 1] - t[0]) * rec.fps + 1e-9)) + 1
        for k in range(frames):
            i = int(np.searchsorted(t[:n], t[0] + k / rec.fps + 1e-9, side="right")) - 1
            pose(i)
            overlay.target = list(ref[: i + 1][track[: i + 1]])
            overlay.path = ref[:n][track] if overlay.target else None  # live: from tracking on
            overlay.trace = list(true[: i + 1][track[: i + 1]])
            enc.write(painter.render(overlay))
    finally:
        enc.close()
        painter.close()
    click.echo(f"replay     {enc.n} frames ({enc.n / rec.fps:.1f} s at {rec.fps:g} fps, "
               f"{rec.size[0]}x{rec.size[1]}) -> {video}")


# --- doctor ------------------------------------------------------------------------------

def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _render_check() -> tuple[bool, str]:
    import mujoco

    xml = ('<mujoco><visual><global offwidth="64" offheight="64"/></visual><worldbody>'
           '<light pos="0 0 1"/><geom type="sphere" size="0.1" rgba="1 0 0 1"/>'
           '<camera name="c" pos="0 0 0.5"/></worldbody></mujoco>')
    try:
        m = mujoco.MjModel.from_xml_string(xml)
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        with mujoco.Renderer(m, 64, 64) as r:
            r.update_scene(d, camera="c")
            img = r.render()
    except Exception as exc:  # noqa: BLE001  (any GL failure: one line)
        return False, f"offscreen render (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')}): {exc}"
    ok = img[32, 32, 0] > 100 and img[0, 0, 0] < img[32, 32, 0]
    return bool(ok), (f"offscreen render 64x64 (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')}):"
                      f" {'a red sphere as expected' if ok else 'wrong image'}")


def _hand_check(name, plugin) -> tuple[bool | None, str]:
    from jacctl import SimulatedHand

    cls = plugin.factory
    if not issubclass(cls, SimulatedHand):
        sdk = getattr(cls, "sdk", None)
        return None, f"hand {name}: hardware (not opened by doctor)" + (
            f", SDK {sdk}" if sdk else "")
    try:
        hand = cls(cls.Config())
        hand.open(np.random.default_rng(0))
        hand.run_dir = None
        nq = getattr(getattr(hand, "model", None), "nq", "?")
        view = _scene_view(hand)
        hand.close()
    except Exception as exc:  # noqa: BLE001  (a missing asset package, a bad file: one line)
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if "--set hand." in msg:  # a generic hand that needs its own files, not a fault
            return None, f"hand {name}: needs configuration ({msg})"
        return False, f"hand {name}: {msg}"
    if view is not None and view.get("ok") is False:
        from jacctl_plugins.aruco.sensor import no_view_line

        return False, f"hand {name}: model builds (nq={nq}) but --sensor aruco cannot run: " \
            + no_view_line(view)
    return True, f"hand {name}: model builds (nq={nq})" + (
        f", desk camera sees the pen marker ({view.get('mount', '?')})" if view else "")


def _scene_view(hand):
    """How the scene's desk camera was placed (jacctl_hands.markers), None without markers."""
    model = getattr(hand, "model", None)
    if model is None:
        return None
    try:
        from jacctl_hands.markers import geometry
    except ImportError:
        return None
    g = geometry(model)
    return None if g is None else g.get("view", {})


def doctor_checks():
    """Yield ``(ok, line)``: ok True (fine), False (a problem), None (information)."""
    import jacctl
    from jacctl import PluginManager

    yield True, f"python {platform.python_version()} ({sys.executable})"
    yield True, f"jacctl {jacctl.__version__}"
    for dist, mod in (("mujoco", "mujoco"), ("numpy", "numpy"),
                      ("opencv-python-headless", "cv2"), ("imageio-ffmpeg", "imageio_ffmpeg")):
        v = _version(dist) or (_version("opencv-python") if mod == "cv2" else None)
        need = mod != "imageio_ffmpeg"
        yield (True if v else (False if need else None)), (
            f"{dist} {v}" if v else f"{dist} not installed" + ("" if need else
                                                              " (only --video needs it)"))
    yield _render_check()
    pm = PluginManager()
    for name, why in sorted(pm.broken.items()):
        yield False, f"plugin {name} does not load: {why}"
    for name, plugin in sorted(pm.all()["hand"].items()):
        yield _hand_check(name, plugin)
    ports = sorted(glob.glob("/dev/ttyUSB*") + glob.glob("/dev/ttyACM*"))
    yield None, f"serial ports: {', '.join(ports) if ports else 'none'}"
    cams = sorted(glob.glob("/dev/video*"))
    yield None, f"cameras: {', '.join(cams) if cams else 'none'}"


@click.command()
def doctor():
    """Check the environment: versions, offscreen rendering, hand assets, ports, cameras."""
    bad = 0
    for ok, line in doctor_checks():
        click.echo(f"{'ok  ' if ok else 'FAIL' if ok is False else 'info'}  {line}")
        bad += ok is False
    if bad:
        click.echo(f"{bad} check(s) failed")
        sys.exit(1)
