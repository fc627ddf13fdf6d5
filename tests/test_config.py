"""Config fields: types, ranges and messages that name the field."""

from dataclasses import dataclass

import pytest

from jacctl import ConfigError, param
from jacctl.config import build, parse_set


@dataclass(frozen=True)
class C:
    lam: float = param(0.9, "forgetting", "(0, 1]")
    n: int = param(3, "count", "[1, 10]")
    mode: str = param("a", "mode", choices=("a", "b"))
    on: bool = param(False, "flag")
    gains: tuple[float, ...] = param((1.0, 2.0), "gains", "[0, inf)")


def test_strings_are_converted_to_field_types():
    c = build(C, {"lam": "1", "n": "4", "mode": "b", "on": "true", "gains": "3, 4.5"}, "k")
    assert c == C(lam=1.0, n=4, mode="b", on=True, gains=(3.0, 4.5))


@pytest.mark.parametrize(
    "values, message",
    [
        ({"lam": 1.5}, r"k\.lam=1\.5 is out of range: allowed \(0, 1\]"),
        ({"lam": 0}, r"k\.lam=0\.0 is out of range"),
        ({"n": "2.5"}, r"k\.n='2\.5': expected an integer"),
        ({"mode": "c"}, r"k\.mode='c' is not allowed: choose one of a, b"),
        ({"zzz": 1}, r"unknown field k\.zzz: k has gains, lam, mode, n, on"),
        ({"lam": "abc"}, r"k\.lam='abc': expected a number"),
        ({"gains": "1,-2"}, r"k\.gains=\(1\.0, -2\.0\) is out of range"),
    ],
)
def test_bad_values_name_the_field_and_range(values, message):
    with pytest.raises(ConfigError, match=message):
        build(C, values, "k")


def test_parse_set():
    assert parse_set(["estimator.r=0.01", "run.seed=3", "estimator.gate=0"]) == {
        "estimator": {"r": "0.01", "gate": "0"}, "run": {"seed": "3"},
    }
    with pytest.raises(ConfigError, match="expected kind.field=value"):
        parse_set(["estimator=3"])
