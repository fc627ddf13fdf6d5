"""The ablation conditions (paper Sec. "Ablations", Table III) as plain run options.

Each condition is a set of ``--set``-style overrides on top of the user's own; no
condition has a code path of its own, so ``jacctl run --set run.freeze_after=12``
reproduces any row's run. The sensing conditions (``15hz-*``) set the ``ground-truth``
or ``aruco`` sensor's rate and latency (``--sensor`` with neither fails in one line).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from jacctl import JacctlError


@dataclass(frozen=True)
class Condition:
    name: str
    label: str
    sets: dict[str, dict[str, Any]] = field(default_factory=dict)
    speed: float | None = None  # task speed factor (resolved against the task's speed)


CONDITIONS: tuple[Condition, ...] = (
    Condition("full", "Fully configured system"),
    Condition("frozen-excitation", "Frozen J, post-excitation", {"run": {"freeze_after": 0.0}}),
    Condition("frozen-12s", "Frozen J, 12 s tracking", {"run": {"freeze_after": 12.0}}),
    Condition("frozen-30s", "Frozen J, 30 s tracking", {"run": {"freeze_after": 30.0}}),
    Condition("no-nullspace", "No grip regularization", {"controller": {"k_pb": 0.0}}),
    Condition("no-anchor", "J forgets toward nothing (the excitation's gains not kept)",
              {"estimator": {"anchor": "off"}}),
    Condition("no-plant", "Joints taken to be where they were told (plant lag not used)",
              {"run": {"plant": False}}),
    Condition("speed-1x", "Speed 1x", speed=1.0),
    Condition("speed-2x", "Speed 2x", speed=2.0),
    Condition("speed-3x", "Speed 3x", speed=3.0),
    Condition("speed-4x", "Speed 4x", speed=4.0),
    # sensing: a 15 Hz loop 0, 1 and 2 frames late, and what pairing and prediction buy
    Condition("15hz-0f", "15 Hz, no latency", {"sensor": {"rate": 15.0}}),
    Condition("15hz-1f", "15 Hz, 1 frame late", {"sensor": {"rate": 15.0, "latency": 1 / 15}}),
    Condition("15hz-1f-nopred", "15 Hz, 1 frame late, no prediction (its gain rule, kp_delay 0.4)",
              {"sensor": {"rate": 15.0, "latency": 1 / 15}, "run": {"predict": False},
               "controller": {"kp_delay": 0.4}}),
    Condition("15hz-1f-nolimit", "15 Hz, 1 frame late, rls step not limited by the delay",
              {"sensor": {"rate": 15.0, "latency": 1 / 15}, "estimator": {"adapt_delays": 0.0}}),
    Condition("15hz-2f", "15 Hz, 2 frames late", {"sensor": {"rate": 15.0, "latency": 2 / 15}}),
    Condition("15hz-2f-nopred", "15 Hz, 2 frames late, no prediction (its gain rule, kp_delay 0.4)",
              {"sensor": {"rate": 15.0, "latency": 2 / 15}, "run": {"predict": False},
               "controller": {"kp_delay": 0.4}}),
    Condition("15hz-2f-nopair", "15 Hz, 2 frames late, last-increment regressor",
              {"sensor": {"rate": 15.0, "latency": 2 / 15}, "run": {"pairing": "last"}}),
    Condition("15hz-2f-fixed", "15 Hz, 2 frames late, gains not derived from the delay",
              {"sensor": {"rate": 15.0, "latency": 2 / 15}, "controller": {"kp_delay": 0.0}}),
    Condition("15hz-2f-consec", "15 Hz, 2 frames late, pairs of consecutive captures",
              {"sensor": {"rate": 15.0, "latency": 2 / 15}, "run": {"pair_s": 0.0}}),
    Condition("15hz-2f-fixedr", "15 Hz, 2 frames late, rls r fixed (not from the noise)",
              {"sensor": {"rate": 15.0, "latency": 2 / 15}, "estimator": {"r": 2e-6}}),
)
BY_NAME = {c.name: c for c in CONDITIONS}


def select(names: str | None) -> list[Condition]:
    """``"full,speed-2x"`` -> those conditions (all when None), in table order."""
    if not names:
        return list(CONDITIONS)
    wanted = [n.strip() for n in names.split(",") if n.strip()]
    bad = [n for n in wanted if n not in BY_NAME]
    if bad:
        raise JacctlError(f"unknown condition {bad[0]!r}; known: {', '.join(BY_NAME)}")
    return [c for c in CONDITIONS if c.name in wanted]


def merge(base: dict[str, dict[str, Any]], extra: dict[str, dict[str, Any]]):
    out = {k: dict(v) for k, v in base.items()}
    for kind, values in extra.items():
        out.setdefault(kind, {}).update(values)
    return out


def resolve(cond: Condition, base: dict[str, dict[str, Any]], task_speed: float | None):
    """The overrides of ``cond`` on top of ``base`` (the user's ``--set``)."""
    sets = merge(base, cond.sets)
    if cond.speed is not None:
        if task_speed is None:
            raise JacctlError(
                f"condition {cond.name}: the task has no speed field; leave the speed "
                "conditions out with --conditions"
            )
        sets = merge(sets, {"task": {"speed": cond.speed * task_speed}})
    return sets
