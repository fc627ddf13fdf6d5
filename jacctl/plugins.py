"""The one place that decides which plugin serves a name.

A package provides plugins by exposing a module under the ``jacctl`` entry-point
group whose hook implementation returns :class:`Plugin` records::

    # pyproject.toml
    [project.entry-points.jacctl]
    mytask = "my_package.mytask"

    # my_package/mytask.py
    from jacctl import Plugin, Task, hookimpl

    @hookimpl
    def jacctl_plugins():
        return [Plugin("task", "spiral", SpiralTask)]

jacctl's own estimators, controllers, sensors, tasks and hands are registered the
same way (see ``pyproject.toml``); the core imports none of them.
"""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass, field
from typing import Any

import pluggy

from . import config as cfgmod
from .errors import PluginError
from .interfaces import Arm, Controller, Estimator, Hand, Sensor, Task


@dataclass(frozen=True)
class Kind:
    """One kind of plugin, defined here once: its name (the ``--NAME`` option of ``jacctl
    run``, the ``[NAME]`` table of a run file), the interface its plugins implement, and
    the plugin a run uses when none is named."""

    name: str
    interface: type
    default: str


KIND_TABLE = (
    Kind("hand", Hand, "shadow"),
    Kind("sensor", Sensor, "ground-truth"),
    Kind("estimator", Estimator, "rls"),
    Kind("controller", Controller, "damped-pinv"),
    Kind("task", Task, "circle"),
    Kind("arm", Arm, "none"),
)
KINDS = tuple(k.name for k in KIND_TABLE)
DEFAULTS = {k.name: k.default for k in KIND_TABLE}
GROUP = "jacctl"

hookspec = pluggy.HookspecMarker(GROUP)
hookimpl = pluggy.HookimplMarker(GROUP)


@dataclass(frozen=True)
class Plugin:
    """A named implementation of one interface.

    kind: one of ``KINDS``. name: what users type (``--hand shadow``).
    factory: a class with a nested ``Config`` dataclass, called as ``factory(config)``.
    summary: one line for ``jacctl plugins``; defaults to the class docstring's first line.

    A class that names itself (``plugin_name = "wuji"``, which its own messages use) is
    registered without writing the name again: ``Plugin("hand", WujiHand)``.
    """

    kind: str
    name: str | type
    factory: type | None = None
    summary: str = ""
    source: str = field(default="", compare=False)

    def __post_init__(self):
        if self.factory is None and isinstance(self.name, type):  # Plugin(kind, Class)
            cls = self.name
            if not isinstance(getattr(cls, "plugin_name", None), str):
                raise ValueError(f"plugin class {cls.__name__} has no plugin_name; use "
                                 f"Plugin(kind, name, {cls.__name__})")
            object.__setattr__(self, "factory", cls)
            object.__setattr__(self, "name", cls.plugin_name)
        if self.kind not in KINDS:
            raise ValueError(f"plugin {self.name!r}: kind must be one of {KINDS}")
        if not hasattr(self.factory, "Config"):
            raise ValueError(f"plugin {self.name!r}: {self.factory.__name__} has no Config")

    @property
    def description(self) -> str:
        doc = (self.factory.__doc__ or "").strip().splitlines()
        return self.summary or (doc[0] if doc else "")


class _Specs:
    @hookspec
    def jacctl_plugins(self) -> list[Plugin]:
        """Return the plugins this module provides."""

    @hookspec
    def jacctl_commands(self) -> list:
        """Return click commands to add to the ``jacctl`` command line (e.g. ``calibrate``)."""

    @hookspec
    def jacctl_step(self, step, parts) -> None:
        """Called after every logged control step of every run (the run folder's own
        ``steps.csv`` is written through this hook, first). ``step``: the
        :class:`jacctl.Step`; ``parts``: ``{kind: plugin instance}`` of the run."""

    @hookspec
    def jacctl_observers(self, options: dict) -> list:
        """Return per-step observers for one ``jacctl run``: callables ``obs(step, parts)``
        (optional ``close()``), given the command's watch options (``video``, ``viewer``,
        ``speed``, ...). Raise :class:`jacctl.JacctlError` for options that cannot work
        here: it is raised before the hand moves."""


class PluginManager:
    """Discovers plugins through entry points and builds them by kind and name."""

    def __init__(self, entry_points: bool = True):
        self._pm = pluggy.PluginManager(GROUP)
        self._pm.add_hookspecs(_Specs)
        self.broken: dict[str, str] = {}  # entry-point name -> why it failed to load
        self._table: dict[str, dict[str, Plugin]] | None = None  # filled on first use
        if entry_points:
            self._load_entry_points()

    def _load_entry_points(self) -> None:
        for ep in importlib.metadata.entry_points(group=GROUP):
            try:
                module = ep.load()
            except ImportError as exc:  # a plugin whose optional dependency is missing
                self.broken[ep.name] = f"{ep.value}: {exc}"
                continue
            if self._pm.is_registered(module):
                continue
            self._pm.register(module, name=f"{ep.dist.name if ep.dist else '?'}:{ep.name}")

    def register(self, module: Any, name: str | None = None) -> None:
        """Register an in-process plugin module or object (mainly for tests and notebooks)."""
        self._pm.register(module, name=name)
        self._table = None

    def unregister(self, module: Any) -> None:
        if self._pm.is_registered(module):
            self._pm.unregister(module)
            self._table = None

    def step(self, step, parts: dict[str, Any]) -> None:
        """Call every ``jacctl_step`` implementation with one logged step."""
        self._pm.hook.jacctl_step(step=step, parts=parts)

    def all(self) -> dict[str, dict[str, Plugin]]:
        """Every plugin by kind and name (collected once through the hook, then cached until
        a module is registered or unregistered). Two plugins claiming one name is an error."""
        if self._table is None:
            table: dict[str, dict[str, Plugin]] = {k: {} for k in KINDS}
            for plugins in self._pm.hook.jacctl_plugins():
                for plugin in plugins:
                    other = table[plugin.kind].get(plugin.name)
                    if other is not None and other.factory is not plugin.factory:
                        raise PluginError(
                            f"two {plugin.kind} plugins are named {plugin.name!r}: "
                            f"{other.factory.__module__} and {plugin.factory.__module__}"
                        )
                    table[plugin.kind][plugin.name] = plugin
            self._table = table
        return self._table

    def commands(self) -> list:
        """Every click command contributed by plugins, in registration order."""
        return [c for cmds in self._pm.hook.jacctl_commands() for c in cmds]

    def observers(self, options: dict) -> list:
        """Every per-step observer plugins attach to a run with these watch options."""
        return [o for obs in self._pm.hook.jacctl_observers(options=options) for o in obs]

    def get(self, kind: str, name: str) -> Plugin:
        plugins = self.all()[kind]
        if name not in plugins:
            if name in self.broken:
                raise PluginError(f"{kind} {name!r} could not be loaded: {self.broken[name]}")
            known = ", ".join(sorted(plugins)) or "none installed"
            raise PluginError(f"unknown {kind} {name!r}; known {kind}s: {known}")
        return plugins[name]

    def build(self, kind: str, name: str, values: dict[str, Any] | None = None) -> Any:
        """Instantiate plugin ``name`` of ``kind`` with its Config built from ``values``."""
        plugin = self.get(kind, name)
        cfg = cfgmod.build(plugin.factory.Config, values or {}, kind)
        return plugin.factory(cfg)
