"""``jacctl serve``: the virtual ORCA (bus on a pty, webcam over HTTP) until Ctrl-C."""

from __future__ import annotations

import os
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

import click

from jacctl import JacctlError

FAULTS = ("silent:ID@T", "corrupt:FRACTION[@T]", "truncate:FRACTION[@T]", "unplug@T",
          "freeze@T", "fps:RATE@T", "kill@T")


def parse_faults(specs) -> dict:
    """``--fault`` specs -> keyword values (times in s since serve started)."""
    out = dict(silent={}, corrupt=0.0, truncate=0.0, garble_from=0.0, unplug_at=-1.0,
               freeze_at=-1.0, slow_at=-1.0, slow_rate=5.0, kill_at=-1.0)
    for spec in specs:
        try:
            what, _, at = spec.partition("@")
            name, _, arg = what.partition(":")
            t = float(at) if at else 0.0
            if name == "silent":
                out["silent"][int(arg)] = t
            elif name in ("corrupt", "truncate"):
                out[name] = float(arg)
                out["garble_from"] = t
                if not 0 <= out[name] <= 1:
                    raise ValueError
            elif name == "unplug":
                out["unplug_at"] = float(at)
            elif name == "freeze":
                out["freeze_at"] = float(at)
            elif name == "fps":
                out["slow_at"], out["slow_rate"] = t, float(arg)
            elif name == "kill":
                out["kill_at"] = float(at)
            else:
                raise ValueError
        except ValueError:
            raise JacctlError(f"--fault {spec!r}: expected one of {', '.join(FAULTS)}") \
                from None
    return out


def _daemon_timer(delay: float, fn, *args) -> None:
    t = threading.Timer(delay, fn, args)
    t.daemon = True  # an exit never waits for it
    t.start()


def _status(server, t0) -> str:
    p, cam, bus = server.plant, server.cam, server.bus
    fps = cam.sent_rate()
    ms = 1e3 * sum(cam.render_s[-30:]) / max(1, len(cam.render_s[-30:]))
    return (f"serve: t={time.monotonic() - t0:6.1f} s  real-time factor {p.rtf():.3f} "
            f"(capacity {p.capacity():.1f}x, worst lag {p.stats['behind_max_s'] * 1e3:.0f} ms)  "
            f"bus {bus.counts['packets']} packets  camera {fps:.1f} fps "
            f"(render {ms:.0f} ms, {cam.late} late, {cam.dropped} dropped)")


@click.command("serve")
@click.option("--hand", "hand_name", default="orca-sim", show_default=True,
              type=click.Choice(["orca-sim"]), help="the simulated hand behind the bus")
@click.option("--set", "sets", multiple=True, metavar="hand.FIELD=VALUE",
              help="simulated hand config, e.g. --set hand.sim_servo_scale=0.5")
@click.option("--folder", type=click.Path(file_okay=False),
              help="where config.yaml, calibration.yaml, grips.json, intrinsics.json and "
                   "tip.json go (default: a new temporary folder)")
@click.option("--width", default=1280, show_default=True, help="webcam image width (px)")
@click.option("--height", default=720, show_default=True, help="webcam image height (px)")
@click.option("--fps", default=15.0, show_default=True, help="webcam frame rate (Hz)")
@click.option("--noise", default=3.0, show_default=True, help="pixel noise (grey levels)")
@click.option("--blur", default=0.7, show_default=True, help="optical blur sigma (px)")
@click.option("--look", type=click.Choice(["collision", "visual"]), default="collision",
              show_default=True, help="render the hand's collision meshes (18k faces, "
                                      "~50 ms a frame here) or its visual ones (82k, ~120 ms)")
@click.option("--window", default=448, show_default=True,
              help="render only this square around the pen marker each frame, pasted into "
                   "the first full frame (0 = every frame in full)")
@click.option("--camera-nice", default=-2, show_default=True,
              help="niceness of the render thread (Linux; below 0 needs root, else it stays "
                   "at 0): below the bus and physics (-5), above the run beside it, so that "
                   "frames are ready within --delay as a webcam's own hardware makes them")
@click.option("--delay", default=0.15, show_default=True,
              help="the webcam's exposure-to-send delay (s): each frame leaves this long "
                   "after its exposure, one that is not ready by then is dropped; 0 = each "
                   "as soon as it is encoded")
@click.option("--frame-log", is_flag=True,
              help="diagnostic: paint each frame's index into its bottom-left edge and "
                   "write frames.csv (index, sim and monotonic capture time, ready, sent, "
                   "the true tip) "
                   "to the folder at exit")
@click.option("--charuco", is_flag=True,
              help="hold the calibration board (jacctl markers --charuco) up to the webcam, "
                   "a new pose every second, for jacctl calibrate camera --device URL")
@click.option("--pivot", is_flag=True,
              help="stop the physics and turn the pen about its tip, a new pose every 0.6 s, "
                   "for jacctl calibrate tip --device URL")
@click.option("--http-port", default=0, show_default=True, help="stream port; 0 = any free")
@click.option("--max-lag", default=1.0, show_default=True,
              help="stop (one line, exit 3) when the physics falls this far behind real time (s)")
@click.option("--no-pen", is_flag=True,
              help="the hand without its pen: for the first `jacctl check` (moving each joint "
                   "alone shifts a held pen in the grip; restart serve with it for the run)")
@click.option("--torque-off", is_flag=True, help="start with torque off (the fingers limp); "
                                                 "default: holding the pen, as a run leaves it")
@click.option("--fault", "faults", multiple=True, metavar="SPEC",
              help="inject a fault, T in s after start: " + ", ".join(FAULTS))
@click.option("--duration", default=0.0, help="stop after this long (s); 0 = until Ctrl-C")
@click.option("--seed", default=0, show_default=True, help="motor offsets, image noise")
@click.option("--status-every", default=5.0, show_default=True,
              help="status line interval (s); 0 = none")
def serve(hand_name, sets, folder, width, height, fps, noise, blur, look, window, camera_nice,
          delay, frame_log, charuco, pivot, http_port, max_lag,
          no_pen, torque_off, faults, duration, seed, status_every):
    """A virtual ORCA hand: orca-sim's physics in real time behind a Dynamixel bus on a
    pseudo-terminal, and its desk camera as an MJPEG webcam. Prints `connect: ...`, the
    options that point `jacctl check/run --hand orca` at it."""
    from .server import Server

    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        if charuco and pivot:
            raise JacctlError("--charuco and --pivot: one calibration at a time")
        if no_pen and pivot:
            raise JacctlError("--no-pen and --pivot: the tip calibration needs the pen")
        fault = parse_faults(faults)
        folder = Path(folder) if folder else Path(tempfile.mkdtemp(prefix="jacctl-serve-"))
        folder.mkdir(parents=True, exist_ok=True)
        server = Server(hand_name, sets, folder, width, height, fps, noise, blur, look,
                        http_port, fault, torque_off, seed, window, camera_nice, delay,
                        frame_log, charuco, pivot, no_pen)
    except JacctlError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)

    def _term(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _term)
    click.echo("connect: " + " ".join(server.connect_options()), err=False)
    if charuco:
        click.echo(f"calibrate: --device {server.stream_url} (the truth: "
                   f"{server.intrinsics})", err=False)
    if pivot:
        click.echo(f"calibrate: --device {server.stream_url} --intrinsics "
                   f"{server.intrinsics} (the truth: {server.tip})", err=False)
    sys.stdout.flush()
    t0 = time.monotonic()
    if fault["kill_at"] >= 0:
        _daemon_timer(fault["kill_at"], os.kill, os.getpid(), signal.SIGKILL)
    if status_every > 0:
        def report():
            while not server.stop.wait(status_every):
                click.echo(_status(server, t0), err=True)
        threading.Thread(target=report, daemon=True).start()
    if duration > 0:
        _daemon_timer(duration, server.stop.set)
    code = 0
    try:
        server.run(max_lag)
    except KeyboardInterrupt:
        pass
    except JacctlError as exc:
        click.echo(f"serve: refused: {exc}", err=True)
        code = 3
    finally:
        server.close()
    click.echo(_status(server, t0).replace("serve:", "serve: stopped:"), err=True)
    sys.exit(code)
