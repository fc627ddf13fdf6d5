"""jacctl: robot hands that write with a grasped pen by learning their task Jacobian online.

The core is small: five interfaces (:mod:`jacctl.interfaces`), the loop
(:mod:`jacctl.loop`), configuration (:mod:`jacctl.config`), the plugin manager
(:mod:`jacctl.plugins`), the run folder and metrics, and the CLI. Every concrete
hand, sensor, estimator, controller and task is a plugin found through the
``jacctl`` entry-point group.

    import jacctl
    result = jacctl.run(hand="shadow", task="circle", seed=0)
    print(result.summary["metrics"]["rmse_xyz_mm"])

What a plugin package may use from the core is what this module exports (``__all__``),
plus the figure helpers of :mod:`jacctl.plots`; no name starting with ``_`` (a test,
``tests/test_boundary.py``, walks every import outside ``jacctl/``).
"""

__version__ = "0.1.0"

from . import cache  # noqa: E402
from .config import build as build_config, param, parse_set  # noqa: E402
from .excitation import CatmullRomSweep  # noqa: E402
from .gl import use_offscreen_gl_if_headless  # noqa: E402
from .metrics import recovery, tracking_metrics  # noqa: E402
from .errors import ConfigError, JacctlError, PluginError  # noqa: E402
from .interfaces import (  # noqa: E402
    Arm, ArmInfo, Controller, Estimator, Hand, HandInfo, Measurement, Sensor, SimulatedHand,
    Task, Timing,
)
from .limits import GripBox, Limit, RangeLimit, RateLimit, UnsafeCommand  # noqa: E402
from .loop import Loop, Phase, RunConfig, Step  # noqa: E402
from .plugins import Plugin, PluginManager, hookimpl  # noqa: E402
from .runlog import RunData, load_run, load_steps, to_toml  # noqa: E402
from .api import plan, run  # noqa: E402

__all__ = [
    # interfaces and the loop
    "Arm", "ArmInfo", "Controller", "Estimator", "Hand", "HandInfo", "Loop", "Measurement",
    "Phase", "RunConfig", "Sensor", "SimulatedHand", "Step", "Task", "Timing",
    # safety limits
    "GripBox", "Limit", "RangeLimit", "RateLimit", "UnsafeCommand",
    # plugins and configuration
    "Plugin", "PluginManager", "hookimpl", "param", "build_config", "parse_set",
    # errors
    "ConfigError", "JacctlError", "PluginError",
    # what plugins may use: the sweep, metrics, run folders, rendering setup, the cache folder
    "cache", "CatmullRomSweep", "recovery", "tracking_metrics", "RunData", "load_run", "load_steps",
    "to_toml", "use_offscreen_gl_if_headless",
    # running
    "plan", "run",
]
