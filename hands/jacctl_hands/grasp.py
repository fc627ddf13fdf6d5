"""Deprecated (one release): the grasp pipeline is :mod:`jacctl_hands.grasping`; a hand
package imports from :mod:`jacctl_hands.api`. Every public name of the previous release's
``jacctl_hands.grasp`` still imports from here, with a DeprecationWarning naming its home
(:mod:`jacctl_hands.moved`)."""

from .moved import forward

_API = "jacctl_hands.api"
__getattr__ = forward(__name__, {
    # the hand API
    "DEFAULT_SCENE": _API, "HandDescription": _API, "SEARCH": _API, "Scene": _API,
    "build_spec": _API, "make_grasp": _API, "validate": _API, "write_grasp": _API,
    # the pipeline's pieces, now internal
    "Pad": "jacctl_hands.grasping.pads", "find_pads": "jacctl_hands.grasping.pads",
    "tripod_ik": "jacctl_hands.grasping.tripod", "mount_for": "jacctl_hands.grasping.settle",
    "settle": "jacctl_hands.grasping.settle",
    "command_jacobian": "jacctl_hands.grasping.poses",
    "POSE_DIRECTIONS": "jacctl_hands.grasping.poses",
    "grip_poses": "jacctl_hands.grasping.poses",
    "circle_test": "jacctl_hands.grasping.validate",
    "yaw_grasp": "jacctl_hands.grasping.pipeline",
    "revalidate": "jacctl_hands.grasping.pipeline",
    "grasp_command": "jacctl_hands.grasping.command",
})
