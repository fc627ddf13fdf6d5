"""Plugin configuration: frozen dataclasses with documented, range-checked fields.

Every plugin class carries a ``Config`` dataclass. Its fields are declared with
:func:`param`, which records a help text and the allowed values, so that a
value from a TOML run file or ``--set kind.field=value`` is converted to the
field's type and checked *before the hand moves*, with a message that names the
field and its allowed range.
"""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from typing import Any

from .errors import ConfigError

_RANGE = re.compile(r"^\s*([\[(])\s*([^,]*)\s*,\s*([^\])]*)\s*([\])])\s*$")


def param(default: Any, help: str, range: str | None = None, choices: tuple | None = None):
    """A config field with a help text and optional range like ``"(0, 1]"`` or choices."""
    if range is not None and not _RANGE.match(range):
        raise ValueError(f"bad range spec {range!r}")
    return dataclasses.field(
        default=default, metadata={"help": help, "range": range, "choices": choices}
    )


def _bound(text: str, default: float) -> float:
    text = text.strip()
    if text in ("", "-inf", "inf"):
        return default if text == "" else float(text)
    try:
        return int(text)  # exact for 64-bit integer bounds
    except ValueError:
        return float(text)


def _in_range(value: float, spec: str) -> bool:
    lo_b, lo, hi, hi_b = _RANGE.match(spec).groups()
    lo_v, hi_v = _bound(lo, -math.inf), _bound(hi, math.inf)
    ok_lo = value >= lo_v if lo_b == "[" else value > lo_v
    ok_hi = value <= hi_v if hi_b == "]" else value < hi_v
    return ok_lo and ok_hi


def fields(cls) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(cls)}


def _coerce(name: str, ftype: Any, value: Any) -> Any:
    """Convert ``value`` (a TOML value or a ``--set`` string) to the field's type."""
    origin = typing.get_origin(ftype)
    if ftype is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "1", "yes", "on"):
            return True
        if isinstance(value, str) and value.lower() in ("false", "0", "no", "off"):
            return False
        raise ConfigError(f"{name}={value!r}: expected true or false")
    if ftype in (int, float):
        kind = "an integer" if ftype is int else "a number"
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise ConfigError(f"{name}={value!r}: expected {kind}")
        if ftype is int:
            if isinstance(value, int):
                return value
            try:
                return int(str(value).strip())  # exact, however large
            except ValueError:
                pass
        try:
            num = float(value)
            if ftype is int:
                if not math.isfinite(num) or num != int(num):
                    raise ValueError
                return int(num)
            return num
        except (TypeError, ValueError, OverflowError):
            raise ConfigError(f"{name}={value!r}: expected {kind}") from None
    if ftype is str:
        if isinstance(value, dict | list | tuple):
            raise ConfigError(f"{name}={value!r}: expected a string")
        return str(value)
    if origin is tuple:
        if isinstance(value, str):
            value = [v for v in value.strip("()[] ").split(",") if v.strip()]
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{name}={value!r}: expected a list, e.g. [{value!r}, ...]")
        (item,) = set(a for a in typing.get_args(ftype) if a is not Ellipsis)
        return tuple(_coerce(name, item, v) for v in value)
    raise TypeError(f"unsupported config field type {ftype!r} for {name}")


def check(cfg: Any, prefix: str) -> None:
    """Raise :class:`ConfigError` for the first field outside its range or choices."""
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        spec, choices = f.metadata.get("range"), f.metadata.get("choices")
        name = f"{prefix}.{f.name}"
        for v in value if isinstance(value, tuple) else (value,):
            if isinstance(v, float) and not math.isfinite(v) and \
                    (spec is None or not _in_range(v, spec)):
                raise ConfigError(f"{name}={value!r}: expected a finite number")
        if spec is not None:
            vals = value if isinstance(value, tuple) else (value,)
            if not all(_in_range(v, spec) for v in vals):
                raise ConfigError(f"{name}={value!r} is out of range: allowed {spec}")
        if choices is not None and value not in choices:
            allowed = ", ".join(map(str, choices))
            raise ConfigError(f"{name}={value!r} is not allowed: choose one of {allowed}")


def build(cls: type, values: dict[str, Any], prefix: str) -> Any:
    """Make ``cls`` from ``values`` (already merged from defaults, files and --set).

    Unknown fields, unconvertible values and values out of range raise
    :class:`ConfigError` naming ``prefix.field``.
    """
    known = fields(cls)
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for key, value in values.items():
        if key not in known:
            names = ", ".join(sorted(known)) or "(none)"
            raise ConfigError(f"unknown field {prefix}.{key}: {prefix} has {names}")
        kwargs[key] = _coerce(f"{prefix}.{key}", hints[key], value)
    cfg = cls(**kwargs)
    check(cfg, prefix)
    return cfg


def describe(cls: type) -> list[tuple[str, Any, str]]:
    """(name, default, help with allowed values) for each field, for docs and the CLI."""
    out = []
    for f in dataclasses.fields(cls):
        text = f.metadata.get("help", "")
        if f.metadata.get("range"):
            text += f" {f.metadata['range']}"
        if f.metadata.get("choices"):
            text += " {" + ", ".join(map(str, f.metadata["choices"])) + "}"
        out.append((f.name, f.default, text))
    return out


def parse_set(items: typing.Iterable[str]) -> dict[str, dict[str, str]]:
    """``["estimator.r=0.01", ...]`` -> ``{"estimator": {"r": "0.01"}}``."""
    out: dict[str, dict[str, str]] = {}
    for item in items:
        key, sep, value = item.partition("=")
        kind, dot, field = key.strip().partition(".")
        if not sep or not dot or not field:
            raise ConfigError(f"--set {item!r}: expected kind.field=value, e.g. sensor.noise=5e-5")
        out.setdefault(kind, {})[field] = value.strip()
    return out
