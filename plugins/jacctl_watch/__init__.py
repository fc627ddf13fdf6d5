"""jacctl_watch: watch a MuJoCo hand write: ``jacctl run --video/--viewer``, ``jacctl replay``,
``jacctl doctor``.

Registered through the ``jacctl`` entry-point group (``watch = "jacctl_watch"``). It
works by duck typing on the hand: a hand with MuJoCo ``model`` and ``data`` attributes
can be recorded, viewed and replayed; it imports no hand package.

* :mod:`.scene`: a camera framed from the hand's and pen's bounding box; the target
  path and the tip trace as drawn geoms;
* :mod:`.state`: ``state.csv`` in the run folder (time, ``qpos``, mocap poses per step),
  what ``jacctl replay`` needs;
* :mod:`.video`: H.264 mp4 recording (the ffmpeg binary of ``imageio-ffmpeg``);
* :mod:`.viewer`: MuJoCo's passive viewer, paced to real time;
* :mod:`.commands`: ``jacctl replay`` and ``jacctl doctor``.

Docs: docs/watch.md.
"""

from __future__ import annotations

from jacctl import hookimpl


@hookimpl
def jacctl_commands():
    from .commands import doctor, replay

    return [replay, doctor]


@hookimpl
def jacctl_observers(options):
    from .state import StateLog

    out = [StateLog()]
    if options.get("viewer"):
        from .viewer import Viewer

        out.append(Viewer(speed=float(options.get("speed") or 1.0),
                          track_s=float(options.get("track_s") or 0.0)))
    if options.get("video"):
        from .video import VideoRecorder

        out.append(VideoRecorder(options["video"], fps=options.get("fps") or 30,
                                 size=options.get("size") or "640x480",
                                 track_s=float(options.get("track_s") or 0.0)))
    return out
