"""Hand ``orca``: the ORCA hand over serial, through the vendor SDK ``orca-core``.

Install ``jacctl[orca]``. The driver talks to orca-core's joint interface
(``set_joint_positions`` / ``get_joint_position``, degrees, orca-core joint names)
and nothing else; inside jacctl everything is radians in :data:`WRITING_JOINTS`
order.

Joints (orca-core v2 names). Controlled, N = 10, in this command order::

    thumb_cmc, thumb_abd, thumb_mcp, thumb_dip,
    index_abd, index_mcp, index_pip,
    middle_abd, middle_mcp, middle_pip

Held at the grip pose (the other 7): wrist, ring_{abd,mcp,pip}, pinky_{abd,mcp,pip}.

Commands are not written from the control loop. A background thread streams
all 17 joints at ``stream_hz`` (>= 100 Hz), moving its command toward the latest
target by at most ``max_rate / stream_hz`` per tick, so the 15-50 Hz loop's
steps reach the servos smoothed and never faster than the rate limit. Each
tick also reads the joints back (``read()`` returns the latest read).

Safety: targets are clipped to the config's ROM (orca-core clamps again);
:meth:`OrcaHand.hold` freezes the target at the current streamed command; if no
command arrives for ``watchdog_s`` (a crashed or interrupted caller) the
streamer holds by itself; :meth:`OrcaHand.close` holds, stops the stream and lets go of
the serial port with torque still on: the motors keep the last command and the pen stays
in the hand. Letting go of the pen is a separate, explicit action: :meth:`OrcaHand.release`
(``jacctl release --hand orca``), or ``hand.release_on_close=true``. See docs/orca.md.

Files live in a user folder (``~/.jacctl/orca`` by default), never in
site-packages: ``config.yaml`` (optional; else the bundled model is read, not
written), ``calibration.yaml`` (written by orca-core's calibration), and
``grips.json`` (the grip pose and excitation poses, see :func:`load_grips`).
See docs/orca.md.
"""

from jacctl import Plugin, hookimpl

from .grips import ALL_JOINTS, DEFAULT_EXCITATION, HELD_JOINTS, WRITING_JOINTS, Grips, load_grips
from .hand import MODELS, OrcaHand
from .port import release_command

__all__ = ["ALL_JOINTS", "DEFAULT_EXCITATION", "HELD_JOINTS", "MODELS", "WRITING_JOINTS",
           "Grips", "OrcaHand", "load_grips", "release_command"]


@hookimpl
def jacctl_plugins():
    return [Plugin("hand", "orca", OrcaHand)]


@hookimpl
def jacctl_commands():
    return [release_command]
