"""jacctl's built-in estimators, controllers and sensors, registered through entry points.

The estimators and the controller are also a library for another project's own control
loop (docs/library.md); these names are public and stay::

    from jacctl_plugins import DampedPinvController, RLSEstimator
"""

from .damped_pinv import DampedPinvController, damped_pinv
from .kalman import KalmanEstimator
from .rls import RLSEstimator

__all__ = ["DampedPinvController", "KalmanEstimator", "RLSEstimator", "damped_pinv"]
