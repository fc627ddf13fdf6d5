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


def test_integers_stay_exact_and_non_finite_numbers_are_refused():
    @dataclass(frozen=True)
    class S:
        seed: int = param(0, "seed", "[0, 9223372036854775807]")
        x: float = param(1.0, "x")
        top: float = param(1.0, "may be inf", "[0, inf]")

    assert build(S, {"seed": "9223372036854775807"}, "k").seed == 2**63 - 1
    assert build(S, {"seed": 2**62 + 1}, "k").seed == 2**62 + 1  # not through a float
    with pytest.raises(ConfigError, match=r"k\.seed=9223372036854775808 is out of range"):
        build(S, {"seed": 2**63}, "k")
    with pytest.raises(ConfigError, match=r"k\.seed='1e400': expected an integer"):
        build(S, {"seed": "1e400"}, "k")
    with pytest.raises(ConfigError, match=r"k\.x=nan: expected a finite number"):
        build(S, {"x": "nan"}, "k")
    with pytest.raises(ConfigError, match=r"k\.x=inf: expected a finite number"):
        build(S, {"x": float("inf")}, "k")
    assert build(S, {"top": "inf"}, "k").top == float("inf")  # its range allows it
    with pytest.raises(ConfigError, match=r"k\.gains=5: expected a list"):
        build(C, {"gains": 5}, "k")
    with pytest.raises(ConfigError, match=r"k\.mode=\[1\]: expected a string"):
        build(C, {"mode": [1]}, "k")


def _same(a, b):
    import math

    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b and type(a) is type(b)


def test_config_toml_round_trips_every_plugin_default_and_odd_values():
    import dataclasses
    import tomllib

    from jacctl import PluginManager
    from jacctl.loop import RunConfig
    from jacctl.runlog import to_toml

    tables = {"run": dataclasses.asdict(RunConfig())}
    for kind, plugins in PluginManager().all().items():
        for name, plugin in plugins.items():
            tables[f"{kind}-{name}"] = {"name": name,
                                        **dataclasses.asdict(plugin.factory.Config())}
    tables["odd"] = {"path": "/tmp/r\u00e9sum\u00e9/\U0001F58A\ufe0f pen.svg", "nan": float("nan"),
                     "inf": float("inf"), "minf": float("-inf"), "seed": 2**63 - 1,
                     "tiny": 5e-324, "quote": 'a "b" \\ c\n', "pair": (1.5, float("nan"))}
    back = tomllib.loads(to_toml(tables))
    assert back.keys() == tables.keys()
    for name, table in tables.items():
        for key, value in table.items():
            assert _same(list(value) if isinstance(value, tuple) else value,
                         back[name][key]), (name, key, value, back[name][key])


def test_a_run_file_rebuilds_the_same_plan(tmp_path):
    import jacctl
    from jacctl.runlog import to_toml

    svg = tmp_path / "d\u00e9ssin \U0001F58A.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><path d="M0 0 L10 0"/></svg>',
                   encoding="utf-8")
    p = jacctl.plan({"task": "svg"}, sets={"task": {"file": str(svg)},
                                           "run": {"seed": 2**63 - 1}})
    (tmp_path / "config.toml").write_text(to_toml(p.tables()), encoding="utf-8")
    again = jacctl.plan(file=tmp_path / "config.toml")
    assert again.tables() == p.tables()
