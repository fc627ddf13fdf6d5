"""``jacctl grasp``: make, validate and write a pen grasp for a MuJoCo hand, and/or
picture one.

::

    jacctl grasp --hand wuji --out wuji_grasp.json            # make a grasp (offline)
    jacctl grasp --hand wuji --out g.json --render g.png      # ... and picture it
    jacctl grasp --hand wuji --render wuji.png                # the hand's grasp (its start pose)
    jacctl grasp --hand shadow --wrist-assisted --out g.json  # Shadow with its wrist

The hand makes its grasp through its classmethod ``make_grasp(config, log, **search)``
(:meth:`jacctl_hands.mujoco.MujocoHand.make_grasp`): the generic pipeline for described
hands, the Shadow Hand's own IK and remount for ``shadow``.
"""

from __future__ import annotations

import dataclasses
import json

import click
import numpy as np

from jacctl import JacctlError


@click.command("grasp")
@click.option("--hand", required=True,
              help="a MuJoCo hand plugin (wuji, orca-sim, mjcf, shadow, ...)")
@click.option("--out", type=click.Path(dir_okay=False), help="grasp file to write")
@click.option("--set", "sets", multiple=True, metavar="hand.FIELD=VALUE",
              help="hand config, e.g. --set hand.description=myhand.toml")
@click.option("--squeeze", type=float, multiple=True, help="squeeze forces to try (N)")
@click.option("--tilt", type=float, help="pen tilt from vertical in the writing pose (deg)")
@click.option("--fingers-only/--wrist-assisted", "fingers_only", default=None,
              help="a grasp for the fingers alone, the wrist held (= --set "
                   "hand.fingers_only=true), or with the wrist (= false); default: the "
                   "hand's default (shadow: fingers only)")
@click.option("--render", "render", type=click.Path(dir_okay=False), metavar="FILE.png",
              help="picture the grasp from two sides: the one made (with --out), else the "
                   "hand's grasp file at the start pose of a run")
def grasp_command(hand, out, sets, squeeze, tilt, fingers_only, render):
    """Find, validate and write a pen grasp for a MuJoCo hand (model-based, offline)."""
    from jacctl import PluginManager
    from jacctl import build_config as build, parse_set

    from ..mujoco import MujocoHand
    from .pipeline import write_grasp

    if not out and not render:
        raise JacctlError("jacctl grasp needs --out FILE (make a grasp) and/or "
                          "--render FILE.png (picture one)")
    if render and not render.lower().endswith(".png"):
        raise JacctlError(f"--render {render}: the picture is a PNG file (FILE.png)")
    plugin = PluginManager().get("hand", hand)
    if not issubclass(plugin.factory, MujocoHand):
        raise JacctlError(f"hand {hand!r} is not a MuJoCo hand; jacctl grasp works for "
                          "MuJoCo hands (wuji, orca-sim, mjcf, shadow, a DescribedHand)")
    values = parse_set(sets).get("hand", {})
    if fingers_only is not None:
        values["fingers_only"] = fingers_only
    cfg = build(plugin.factory.Config, values, "hand")
    passed = True
    if out:
        search = {"squeeze": tuple(squeeze)} if squeeze else {}
        if tilt is not None:
            search["tilt_deg"] = tilt
        dj = plugin.factory.make_grasp(cfg, log=lambda s: click.echo(s, err=True), **search)
        write_grasp(dj, out)
        rep = dj["validation"]
        passed = rep["passed"]
        click.echo(json.dumps(rep, indent=1))
        click.echo(f"{'passed' if passed else 'FAILED: ' + ', '.join(rep['failed'])}; "
                   f"wrote {out} (use it with --set hand.grasp={out})", err=True)
        cfg = dataclasses.replace(cfg, grasp=str(out))
    if render:
        from .render import render_grasp

        h = plugin.factory(cfg)
        h.open(np.random.default_rng(0))
        try:
            render_grasp(h.model, h.data, render, title=hand)
        finally:
            h.close()
        click.echo(f"wrote {render} (the grasp {cfg.grasp or 'the hand ships'}, "
                   "two views)", err=True)
    if not passed:
        raise SystemExit(1)
