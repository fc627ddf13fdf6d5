"""jacctl_serve: a virtual ORCA hand to rehearse the hardware path on (``jacctl serve``).

orca-sim's MuJoCo physics runs in real time behind a Dynamixel Protocol 2.0 bus on a
pseudo-terminal (:mod:`.protocol`, :mod:`.servo`, :mod:`.bus`, :mod:`.plant`), and its
desk camera is served as an MJPEG webcam over HTTP (:mod:`.webcam`). The unchanged
``orca`` hand driver (orca-core and dynamixel-sdk underneath) and the ``aruco`` sensor's
webcam source open them like a USB adapter and an IP camera. :mod:`.files` writes the
config, calibration, grips, intrinsics and tip files a person makes for a real hand.

Registered through the ``jacctl`` entry-point group (``serve = "jacctl_serve"``). Docs:
docs/orca.md ("Rehearsing on the virtual hand").
"""

from __future__ import annotations

from jacctl import hookimpl


@hookimpl
def jacctl_commands():
    from .command import serve

    return [serve]
