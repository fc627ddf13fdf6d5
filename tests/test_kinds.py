"""Plugin kinds are defined once (interface, default, CLI option) and the plugin table is
collected once through the hook, then cached until the registrations change."""

from dataclasses import dataclass

import pytest

from jacctl import Plugin, PluginManager, Task, hookimpl
from jacctl.cli import run as run_command
from jacctl.plugins import DEFAULTS, KIND_TABLE, KINDS


def test_every_kind_has_an_interface_a_default_and_a_run_option():
    pm = PluginManager()
    options = {p.name for p in run_command.params}
    for kind in KIND_TABLE:
        assert kind.name in options  # --hand, --sensor, ...
        plugin = pm.get(kind.name, kind.default)
        assert issubclass(plugin.factory, kind.interface)
    assert KINDS == tuple(DEFAULTS)


class Dot(Task):
    @dataclass(frozen=True)
    class Config:
        pass

    def __init__(self, config=Config()):
        pass

    def reset(self, x0, reach=None):
        pass

    def reference(self, t):
        raise NotImplementedError

    duration = 1.0


class _Dots:
    @hookimpl
    def jacctl_plugins(self):
        return [Plugin("task", "dot", Dot)]


def test_the_table_is_cached_and_refreshed_on_registration():
    pm = PluginManager()
    first = pm.all()
    assert pm.all() is first  # not rebuilt on every lookup
    extra = _Dots()
    pm.register(extra)
    assert "dot" in pm.all()["task"] and pm.all() is not first
    pm.unregister(extra)
    assert "dot" not in pm.all()["task"]


def test_a_class_that_names_itself_is_registered_under_that_name():
    class Named(Dot):
        plugin_name = "named-dot"

    assert Plugin("task", Named).name == "named-dot"
    assert Plugin("task", Named).factory is Named
    with pytest.raises(ValueError, match="no plugin_name"):
        Plugin("task", Dot)
