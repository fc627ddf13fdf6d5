"""``jacctl check``: a bring-up check for a hand, through the Hand interface only.

Opens the hand, reads every controlled joint, then moves each joint in turn by
``--amplitude`` (toward the side of its range with more room) and back, reading
it back each time. Moves are ramped at the hand's own rate limit
(``HandInfo.max_rate``) with the loop's safety guard, and the command is re-sent
every poll, as the control loop does. A joint passes when

* it arrives: after the move out it reads, within tolerance, either where the commanded
  motion puts it from where it sat at the grip (still loaded as there) or at its command
  (a move away from the pen releases the squeeze: Wuji's index and middle MCP flexion sit
  0.02 rad short under the grip and read their command once moved 0.05 rad off the pen),
  and it moved toward the command by the tolerance (or half the amplitude), so that a
  dead joint sitting near the target by its offset does not pass; a move stopped by the
  pen or a neighbouring finger fails as a hardstop does (Wuji's middle_mcp_abd, 0.026
  rad short of a 0.05 rad move toward the middle finger's more open side),
* it returns: it reads where it read at the grip pose, within tolerance, after the move back,
* nothing else moved: every other joint stays within tolerance of where it was
  (this catches a joint-name or joint-order mix-up at the driver edge).

Motions are measured from where each joint reads once the grip pose is commanded (the
``at grip`` column: reading - command there). A hand holding a pen sits away from its
grip command by design: the squeeze is commanded into the pen (a joint under a stiff
servo reads 0.02-0.04 rad short on Wuji), and judging absolute readings failed joints
that follow every command. A joint whose offset exceeds ``--amplitude`` did not reach the
grip pose at all, and fails.

Then, with ``--step`` (0.02 rad by default; 0 skips it), each joint's step response
under the grip's load (:func:`step_response`): from the grip, the joint alone is
commanded a small step at once, and the command is held while the joint is read (for
``--window`` s, or until no joint moves 1 % of the step in 0.1 s); the
check prints the 63 % rise time (the first reading at 63 % of the step, interpolated
between reads) and the fraction of the step reached at the end of the window, per joint
and as medians (a joint that never reaches 63 % prints ``never`` and counts as the
slowest in the median). Informational: it does
not fail the check. On a simulated hand it reads every 2 ms of simulated time; on
hardware at the poll interval, stamped with the host clock.

Exit status: 0 all joints pass, 1 a joint fails (or Ctrl-C: the hand is held,
then closed), 2 a user error (one line: unknown hand, bad --set, no hand attached).

On a simulated hand the check advances simulation time instead of sleeping.
"""

from __future__ import annotations

import dataclasses
import signal
import sys
import time

import click
import numpy as np

from . import config as cfgmod
from .errors import JacctlError
from .interfaces import Hand, SimulatedHand
from .loop import guard
from .plugins import PluginManager

POLL_S = 0.01  # command / read interval while a joint moves (s)
SIM_POLL_S = 0.002  # read interval of the step response on a simulated hand (s)
RISE = 1.0 - np.exp(-1.0)  # the 63 % of a first-order lag's time constant
SETTLE_S, SETTLED = 0.1, 0.01  # a step is over once no joint moved 1 % of it in 0.1 s
STABLE_READS = 3  # consecutive in-tolerance reads that count as arrived


def _wait(hand: Hand, dt: float) -> None:
    if isinstance(hand, SimulatedHand):
        hand.advance(hand.time + dt)
    else:
        time.sleep(dt)


def move(hand: Hand, info, q_cmd: np.ndarray, target: np.ndarray, tolerance: float,
         settle_s: float, watch=slice(None), offset=0.0) -> tuple[np.ndarray, np.ndarray]:
    """Ramp the command from ``q_cmd`` to ``target`` at the hand's rate limit, then keep
    commanding it until the ``watch`` joints read within ``tolerance`` of it (plus
    ``offset``, where they sit under load) for a few polls or ``settle_s`` passes.
    Returns (last command, last reading)."""
    while not np.array_equal(q_cmd, target):
        q_cmd = guard(target, q_cmd, info, POLL_S)
        if np.allclose(q_cmd, target, rtol=0, atol=1e-12):
            q_cmd = target.copy()
        hand.command(q_cmd)
        _wait(hand, POLL_S)
    stable, waited = 0, 0.0
    while True:
        hand.command(q_cmd)
        q, _ = hand.read()
        stable = stable + 1 if np.all(np.abs(q - q_cmd - offset)[watch] <= tolerance) else 0
        if stable >= STABLE_READS or waited >= settle_s:
            return q_cmd, q
        _wait(hand, POLL_S)
        waited += POLL_S


def _resolve(hand_name: str, mock: bool, sets: tuple[str, ...]):
    values = cfgmod.parse_set(sets)
    other = sorted(set(values) - {"hand"})
    if other:  # the same options as `jacctl run` (a `jacctl serve` connect line): not ours
        click.echo(f"jacctl check: ignoring --set {', '.join(k + '.*' for k in other)} "
                   "(the check uses the hand only)", err=True)
    plugin = PluginManager().get("hand", hand_name)
    hand_values = dict(values.get("hand", {}))
    if mock:
        if "mock" not in cfgmod.fields(plugin.factory.Config):
            raise JacctlError(f"hand {hand_name!r} has no mock (its Config has no 'mock' field)")
        hand_values["mock"] = True
    cfg = cfgmod.build(plugin.factory.Config, hand_values, "hand")
    return plugin, cfg


def _fmt(v: float, signed: bool = False) -> str:
    return f"{v:+10.4f}" if signed else f"{v:10.4f}"


def run_check(hand: Hand, amplitude: float, tolerance: float, settle_s: float,
              echo=click.echo) -> tuple[bool, list[dict]]:
    """Run the check on an opened hand; return (all passed, one row per joint)."""
    info = hand.info
    q_start, _ = hand.read()
    if q_start.shape != (info.n,) or not np.all(np.isfinite(q_start)):
        raise JacctlError(f"the hand read {q_start!r} for {info.n} joints")
    base = np.clip(np.asarray(info.q_grip, float), info.lower, info.upper)
    q_cmd, q_base = move(hand, info, base.copy(), base, tolerance, settle_s)
    offset = q_base - base  # where each joint sits under the grip's load
    rows = []
    echo(f"{'joint':<14}{'start':>10}{'at grip':>10}{'commanded':>10}{'measured':>10}"
         f"{'error':>10}{'back':>10}{'crosstalk':>10}  pass      (rad)")
    for j, name in enumerate(info.joints):
        room_up, room_down = info.upper[j] - base[j], base[j] - info.lower[j]
        sign = 1.0 if room_up >= room_down else -1.0
        a = min(amplitude, 0.9 * max(room_up, room_down))
        target = base.copy()
        target[j] += sign * a
        q_cmd, q_out = move(hand, info, q_cmd, target, tolerance, settle_s, [j], offset)
        q_cmd, q_back = move(hand, info, q_cmd, base, tolerance, settle_s, [j], offset)
        others = np.delete(np.arange(info.n), j)
        cross = float(np.max(np.abs(q_out[others] - q_base[others]), initial=0.0))
        # arrived: loaded as at the grip (moved by the command from where it sat), or
        # unloaded (a move away from the pen releases the squeeze: at its command)
        err = min(float((q_out[j] - q_base[j]) - (target[j] - base[j])),
                  float(q_out[j] - target[j]), key=abs)
        back = float(q_back[j] - q_base[j])
        moved = sign * float(q_out[j] - q_base[j])  # toward the command: not a dead joint
        ok = abs(err) <= tolerance and abs(back) <= tolerance and cross <= tolerance \
            and abs(offset[j]) <= amplitude and moved >= min(tolerance, a / 2)
        rows.append(dict(joint=name, start=float(q_start[j]), at_grip=float(offset[j]),
                         commanded=float(target[j]), measured=float(q_out[j]), error=err,
                         back=back, crosstalk=cross, passed=ok))
        echo(f"{name:<14}{_fmt(q_start[j])}{_fmt(offset[j], True)}{_fmt(target[j])}"
             f"{_fmt(q_out[j])}{_fmt(err, True)}{_fmt(back, True)}{_fmt(cross)}"
             f"  {'ok' if ok else 'FAIL'}")
    return all(r["passed"] for r in rows), rows


def _rise(t: np.ndarray, y: np.ndarray, level: float) -> float | None:
    """First time ``y`` reaches ``level`` (linear between samples), or None."""
    hit = np.flatnonzero(y >= level)
    if hit.size == 0:
        return None
    k = int(hit[0])
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (level - y[k - 1]) / (y[k] - y[k - 1]) * (t[k] - t[k - 1]))


def step_response(hand: Hand, step: float, window: float, echo=click.echo) -> list[dict]:
    """Each joint in turn: from the grip, command ``step`` rad (toward the side with more
    room) at once, hold it reading the joint for ``window`` s or until the joints settle,
    command the grip again and wait as long. One row per joint: ``rise_s`` (63 % rise,
    None if never), ``fraction`` (of the step reached at the end), printed with the
    medians."""
    info = hand.info
    sim = isinstance(hand, SimulatedHand)
    dt = SIM_POLL_S if sim else POLL_S
    clock = (lambda: hand.time) if sim else time.perf_counter
    base = np.clip(np.asarray(info.q_grip, float), info.lower, info.upper)

    def hold(cmd, joint=None, s=step):
        """Command ``cmd`` until ``window`` passes or the joints settle (no joint moved
        more than ``SETTLED`` of the step over the last ``SETTLE_S``)."""
        t0, q0 = clock(), hand.read()[0]
        ts, qs = [], []
        while clock() - t0 < window:
            hand.command(cmd)
            _wait(hand, dt)
            ts.append(clock() - t0)
            qs.append(hand.read()[0])
            back = np.searchsorted(ts, ts[-1] - SETTLE_S, side="right") - 1
            if back >= 0 and np.max(np.abs(qs[-1] - qs[back])) < SETTLED * step:
                break
        ys = [(q[joint] - q0[joint]) / s for q in qs] if joint is not None else []
        return np.array(ts), np.array(ys)

    hold(base)
    echo(f"step response: {step:g} rad, at once, held {window:g} s, under what the hand holds")
    echo(f"{'joint':<14}{'rise 63 %':>12}{'reached':>10}")
    rows = []
    for j, name in enumerate(info.joints):
        sign = 1.0 if info.upper[j] - base[j] >= base[j] - info.lower[j] else -1.0
        target = base.copy()
        target[j] += sign * step
        t, y = hold(target, j, sign * step)
        rise = _rise(t, y, RISE)
        frac = float(y[-1]) if y.size else float("nan")
        rows.append(dict(joint=name, rise_s=rise, fraction=frac))
        echo(f"{name:<14}{'never' if rise is None else f'{1e3 * rise:.0f} ms':>12}"
             f"{frac:>10.2f}")
        hold(base)
    rises = [np.inf if r["rise_s"] is None else r["rise_s"] for r in rows]
    never = int(np.sum(np.isinf(rises)))
    med = float(np.median(rises))      # a joint that never reaches 63 % counts as slowest
    med = f"{1e3 * med:.0f} ms" if np.isfinite(med) else f"over {1e3 * window:.0f} ms"
    echo(f"step response: median 63 % rise {med}"
         f"{f' ({never} joints never reach 63 %)' if never else ''}, median fraction "
         f"reached {float(np.median([r['fraction'] for r in rows])):.2f}")
    return rows


@click.command()
@click.option("--hand", "hand_name", required=True, help="hand plugin to check, e.g. orca")
@click.option("--mock", is_flag=True,
              help="set hand.mock=true (hands whose Config has a mock field)")
@click.option("--amplitude", type=float, default=0.05, show_default=True,
              help="how far each joint moves and back (rad)")
@click.option("--tolerance", type=float, default=0.02, show_default=True,
              help="largest arrival, return and crosstalk error that passes (rad)")
@click.option("--settle", "settle_s", type=float, default=1.0, show_default=True,
              help="longest wait for a joint to arrive after its command ramp (s)")
@click.option("--step", type=float, default=0.02, show_default=True,
              help="step response: each joint stepped this far at once (rad); 0 = skip")
@click.option("--window", type=float, default=0.5, show_default=True,
              help="how long each step is held and read (s)")
@click.option("--set", "sets", multiple=True, metavar="hand.FIELD=VALUE",
              help="override one hand config field, e.g. --set hand.port=/dev/ttyUSB0")
def check(hand_name, mock, amplitude, tolerance, settle_s, step, window, sets):
    """Bring-up check: read every joint, move each a little and back, print pass/fail."""
    t0 = time.perf_counter()
    try:
        if not amplitude > 0:
            raise JacctlError(f"--amplitude={amplitude} must be > 0")
        if not 0 < tolerance < amplitude:
            raise JacctlError(f"--tolerance={tolerance} must be > 0 and below --amplitude")
        if not settle_s >= 0:
            raise JacctlError(f"--settle={settle_s} must be >= 0")
        if not 0 <= step <= 0.05:
            raise JacctlError(f"--step={step} must be in [0, 0.05] rad (0 = no step response)")
        if not 0 < window <= 5:
            raise JacctlError(f"--window={window} must be in (0, 5] s")
        plugin, cfg = _resolve(hand_name, mock, sets)
        hand = plugin.factory(cfg)
        info = hand.open(np.random.default_rng(0))
    except JacctlError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except KeyboardInterrupt:  # the hand closes itself when interrupted while opening
        click.echo("interrupted while opening the hand", err=True)
        sys.exit(1)
    fields = {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)}
    click.echo(f"jacctl check: hand={hand_name}{' (mock)' if fields.get('mock') else ''} "
               f"{info.n} joints, amplitude {amplitude:g} rad, tolerance {tolerance:g} rad, "
               f"opened in {time.perf_counter() - t0:.2f} s")
    code = 1
    try:
        passed, rows = run_check(hand, amplitude, tolerance, settle_s)
        if step:
            step_response(hand, step, window)
        n_ok = sum(r["passed"] for r in rows)
        word = "passed" if passed else "FAILED"
        click.echo(f"check {word}: {n_ok}/{len(rows)} joints in "
                   f"{time.perf_counter() - t0:.1f} s")
        click.echo("if the hand held a pen, seat it again before a run: moving each joint "
                   "alone shifts a held pen in the grip")
        code = 0 if passed else 1
    except KeyboardInterrupt:
        click.echo("interrupted: hand held, then closed", err=True)
    except JacctlError as exc:
        click.echo(f"error: {exc}", err=True)
        code = 2
    finally:
        hand.hold()
        hand.close()
    sys.exit(code)


def main(argv=None) -> None:
    """``python -m jacctl.check``: the command alone, SIGTERM handled like Ctrl-C."""

    def _term(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _term)
    check.main(args=argv, prog_name="jacctl check")


if __name__ == "__main__":
    main()
