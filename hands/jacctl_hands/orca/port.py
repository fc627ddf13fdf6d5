"""The ORCA hand's serial port through orca-core: quiet calls, reads that wait for bytes
instead of spinning, letting go of the port with torque on (the pen stays held), the
explicit release, and ``jacctl release``."""

from __future__ import annotations

import contextlib
import io
import logging

from jacctl import JacctlError

from .grips import _one_line

log = logging.getLogger("jacctl.orca")


@contextlib.contextmanager
def _quiet():
    """Keep orca-core's prints and warnings off the terminal: the driver reports problems
    itself, in one line (they are kept at debug level on ``jacctl.orca``)."""
    out, lib = io.StringIO(), logging.getLogger("orca_core")
    level = lib.level
    lib.setLevel(logging.ERROR)
    try:
        with contextlib.redirect_stdout(out):
            yield
    finally:
        lib.setLevel(level)
        if out.getvalue().strip():
            log.debug("orca-core: %s", out.getvalue().strip())


#: how long one serial read may wait for bytes (s); see :func:`_poll_gently`
RX_POLL_S = 0.002


def _poll_gently(orca) -> None:
    """Let the SDK's serial reads wait for bytes instead of spinning.

    dynamixel-sdk opens the port with ``timeout=0`` and polls it in a loop until a status
    packet is complete or its packet timeout (~34 ms) passes: one core busy for every
    transaction. On a small machine that core is taken from whatever answers (on the
    virtual hand, the servos themselves: reads timed out and the 100 Hz stream ran at
    ~27 Hz). A read that waits up to ``RX_POLL_S`` for the bytes it asks for returns as soon
    as they arrive, so the SDK's own timeout logic is unchanged."""
    ser = getattr(getattr(orca.motor_client, "port_handler", None), "ser", None)
    if ser is not None and getattr(ser, "timeout", None) == 0:
        ser.timeout = RX_POLL_S


@contextlib.contextmanager
def _gentle_ports():
    """While orca-core connects (pings every motor, probes the bus), the ports the SDK opens
    wait for bytes as :func:`_poll_gently` makes them do afterwards: the spinning reads took
    the CPU from the servos' answers and pings were lost (a motor missed at connect is out
    for the session). The SDK's ``PortHandler`` is swapped for a subclass for the duration."""
    try:
        import dynamixel_sdk
    except ImportError:
        yield
        return
    base = dynamixel_sdk.PortHandler

    class GentlePortHandler(base):
        def setupPort(self, cflag_baud):
            ok = super().setupPort(cflag_baud)
            if getattr(self.ser, "timeout", None) == 0:
                self.ser.timeout = RX_POLL_S
            return ok

    dynamixel_sdk.PortHandler = GentlePortHandler
    try:
        yield
    finally:
        dynamixel_sdk.PortHandler = base


def _release(orca) -> None:
    try:
        with _quiet():
            ok, msg = orca.disconnect()  # torque off on every motor, then the port closes
        if not ok:
            log.warning("orca: %s", msg)
    except Exception as exc:  # noqa: BLE001 - closing must not raise over the cause
        log.warning("orca: disconnect failed: %s", _one_line(exc))


#: orca-core hands closed with torque on: kept referenced, so that orca-core's ``__del__``
#: (which calls ``disconnect()``, torque off) cannot run while the process lives
_KEPT: list = []


def _keep_torque(orca) -> None:
    """Let go of the serial port and leave torque on (the motors hold their last goal).

    orca-core 0.12 has no public call for this: ``OrcaHand.disconnect()``, the motor
    client's ``disconnect()`` and ``disconnect_fixed_lock_order()``, its exit handler
    ``MotorClient.cleanup_open_clients`` and the ``__del__`` of the hand and of the client
    all disable torque before the port closes. The missing call is a
    ``disconnect(disable_torque=False)`` on the hand (and its client). Until it exists:
    take the client out of orca-core's exit registry (the public ``MotorClient.OPEN_CLIENTS``),
    close a real port through the SDK's port handler (``is_connected()`` is then False and
    every torque-off path above skips the bus), and keep the hand object referenced.
    """
    client = orca.motor_client
    if client is None:
        return
    type(client).OPEN_CLIENTS.discard(client)
    close_port = getattr(client.port_handler, "closePort", None)  # the mock's has none
    if close_port is not None:
        try:
            close_port()
        except Exception as exc:  # noqa: BLE001 - closing must not raise over the cause
            log.warning("orca: closing the port failed: %s", _one_line(exc))
    _KEPT.append(orca)


def _release_command():
    import click

    @click.command("release")
    @click.option("--hand", "hand_name", default="orca", show_default=True,
                  help="a hardware hand with a release() (orca)")
    @click.option("--mock", is_flag=True, help="set hand.mock=true")
    @click.option("--set", "sets", multiple=True, metavar="hand.FIELD=VALUE",
                  help="hand config, e.g. --set hand.port=/dev/ttyUSB0")
    def release_command(hand_name, mock, sets):
        """Let go of the pen: disable the hand's torque (a run ends holding it)."""
        from jacctl import PluginManager
        from jacctl import build_config as build, parse_set

        try:
            plugin = PluginManager().get("hand", hand_name)
            values = dict(parse_set(sets).get("hand", {}), **({"mock": True} if mock else {}))
            cfg = build(plugin.factory.Config, values, "hand")
            if not hasattr(plugin.factory, "release"):
                raise JacctlError(f"hand {hand_name!r} has no release (it holds nothing "
                                  "after a run)")
            plugin.factory(cfg).release()
        except JacctlError as exc:
            click.echo(f"error: {exc}", err=True)
            raise SystemExit(2) from None
        click.echo(f"released: hand {hand_name} has torque off", err=True)

    return release_command


release_command = _release_command()
