"""A MuJoCo hand written against the previous release's docs, run for one release.

Those docs showed a hand whose ``Config`` is a plain frozen dataclass (``task``, ``grasp``,
``max_rate``, ``start_noise``) and whose ``__init__(self, config)`` only sets
``self.config``. This release's hand reads more fields (``axes``, ``fingers_only``,
``markers``, ...) from a config that subclasses :class:`MujocoHandConfig`, so such a
class gets, when it is defined, a ``Config`` that does: the base's fields, then the old
class's own with their defaults and help (its ``task``, which meant the axes, becomes
``axes``), with one DeprecationWarning that says what to change.
"""

from __future__ import annotations

import dataclasses
import typing
import warnings


def upgrade_config(cls: type, root: type) -> None:
    """Give ``cls`` a ``Config`` that subclasses ``root`` if its own does not."""
    own = cls.__dict__.get("Config")
    if not (isinstance(own, type) and dataclasses.is_dataclass(own)) or issubclass(own, root):
        return
    base = next(k.Config for k in cls.__mro__[1:]
                if isinstance(getattr(k, "Config", None), type) and issubclass(k.Config, root))
    cls.Config = upgraded(own, base)
    warnings.warn(
        f"jacctl: {cls.__qualname__}.Config does not subclass {base.__name__} "
        f"(jacctl_hands.api); it runs as one that does for one release (its 'task' field is "
        f"'axes' now): write `class Config({base.__name__}):` with only your own fields, read "
        f"config.axes, and call super().__init__(config) in __init__ (or drop it)",
        DeprecationWarning, stacklevel=4)


def upgraded(own: type, base: type) -> type:
    """A frozen dataclass subclassing ``base`` with ``own``'s fields (``task`` -> ``axes``)."""
    hints = typing.get_type_hints(own)
    known = {f.name for f in dataclasses.fields(base)}
    specs = []
    for f in dataclasses.fields(own):
        name = "axes" if f.name == "task" and "axes" in known else f.name
        specs.append((name, hints[f.name], dataclasses.field(
            default=f.default, default_factory=f.default_factory, metadata=f.metadata)))
    new = dataclasses.make_dataclass(own.__name__, specs, bases=(base,), frozen=True)
    new.__module__, new.__qualname__ = own.__module__, own.__qualname__
    new.__doc__ = own.__doc__
    return new


def as_config(cls: type, config, root: type):
    """``config`` as an instance of ``cls.Config`` if it is an old-style one (made before
    the class was upgraded, e.g. an ``__init__`` default ``config=Config()``), with its
    values; any other config as it is."""
    if isinstance(config, root) or not dataclasses.is_dataclass(config):
        return config
    values = dataclasses.asdict(config)
    if "task" in values and "axes" not in values:
        values["axes"] = values.pop("task")
    known = {f.name for f in dataclasses.fields(cls.Config)}
    return cls.Config(**{k: v for k, v in values.items() if k in known})
