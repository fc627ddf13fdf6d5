"""jacctl: robot hands that write with a grasped pen by learning their task Jacobian online.

The core is small: five interfaces (:mod:`jacctl.interfaces`), the loop
(:mod:`jacctl.loop`), configuration (:mod:`jacctl.config`), the plugin manager
(:mod:`jacctl.plugins`), the run folder and metrics, and the CLI. Every concrete
hand, sensor, estimator, controller and task is a plugin found through the
``jacctl`` entry-point group.

    import jacctl
    result = jacctl.run(hand="shadow", task="circle", seed=0)
    print(result.summary["metrics"]["rmse_xyz_mm"])
"""

__version__ = "0.1.0"

from .config import param  # noqa: E402
from .errors import ConfigError, JacctlError, PluginError  # noqa: E402
from .interfaces import (  # noqa: E402
    Controller, Estimator, Hand, HandInfo, Measurement, Sensor, SimulatedHand, Task, Timing,
)
from .limits import GripBox, Limit, RangeLimit, RateLimit, UnsafeCommand  # noqa: E402
from .loop import Loop, RunConfig, Step  # noqa: E402
from .plugins import Plugin, PluginManager, hookimpl  # noqa: E402
from .runlog import RunData, load_run  # noqa: E402
from .api import plan, run  # noqa: E402

__all__ = [
    "Controller", "ConfigError", "Estimator", "GripBox", "Hand", "HandInfo", "JacctlError",
    "Limit", "Loop", "Measurement", "Plugin", "PluginError", "PluginManager", "RangeLimit",
    "RateLimit", "RunConfig", "RunData", "Sensor", "SimulatedHand", "Step", "Task", "Timing",
    "UnsafeCommand", "hookimpl", "load_run", "param", "plan", "run",
]
