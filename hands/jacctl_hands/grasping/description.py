"""What the grasp pipeline needs to know about a hand: :class:`HandDescription`.

A description is a small TOML file (hand ``mjcf``, docs/new-hand.md) or a dict in a
hand package (``wuji``, ``orca-sim``). Every key is checked: an unknown key, also inside
``[scene]``, ``[pen]``, ``[mount]`` and ``[search]``, fails in one line naming the known
ones. The scene keys and their units are :data:`jacctl_hands.mujoco.scene.SCENE_KEYS`,
the search keys :data:`SEARCH_KEYS`.
"""

from __future__ import annotations

import importlib.util
import tomllib
from collections.abc import Callable
import functools
from dataclasses import dataclass, field, fields
from pathlib import Path

from jacctl import JacctlError

from ..axes import note_task
from ..mujoco.scene import SCENE_KEYS, check_keys

#: search key -> (default, what it is, with its unit)
SEARCH_KEYS = {
    "squeeze": ((1.0, 2.0, 0.5), "squeeze forces tried in turn, per contact (N)"),
    "tilt_deg": (0.0, "pen tilt from vertical in the writing pose, top toward -x (deg)"),
    "tip_gap": (0.006, "height of the keyframe tip above the desk (m)"),
    "ik_starts": (6, "random starts of the tripod fit per seed (1)"),
    "ik_seeds": ((0, 1), "seeds of the tripod fit, tried in turn (1)"),
    "amplitude": (0.003, "tip displacement of each grip pose (m)"),
    "delta": (0.01, "command step of the finite-difference Jacobian (rad)"),
    "max_dq": (0.05, "largest joint move of a grip pose from the grip (rad)"),
    "yaw_deg": (0.0, "turn the finished grasp about the vertical (deg)"),
    "pad_frac": ((0.6,), "where the pads sit on the fingertips, a fraction of the way from "
                         "the distal joint to the tip, tried in turn (1)"),
    "relax_s": ((0.0,), "after the release, the pen's contacts without torsional and "
                        "rolling friction this long, before the settle, tried in turn (s)"),
}
#: the search defaults
SEARCH = {k: v for k, (v, _) in SEARCH_KEYS.items()}
#: the search keys whose values are tried in turn: a single value is a list of one
TRIED = tuple(k for k, (v, _) in SEARCH_KEYS.items() if isinstance(v, tuple))


def search_params(*layers: dict) -> dict:
    """:data:`SEARCH` overridden by ``layers`` in order, each key of :data:`TRIED` a tuple
    (``pad_frac = 0.45`` written by hand means ``(0.45,)``)."""
    p = {k: v for layer in (SEARCH, *layers) for k, v in layer.items()}
    return {k: (tuple(v) if isinstance(v, list | tuple) else (v,)) if k in TRIED else v
            for k, v in p.items()}
#: TOML-friendly tables folded into ``scene``: [pen] radius -> pen_radius, [mount] pos ...
_PEN_KEYS = {"radius": "pen_radius", "length": "pen_length", "mass": "pen_mass",
             "tip_offset": "tip_offset"}
_MOUNT_KEYS = {"pos": "mount_pos", "quat": "mount_quat"}


@dataclass
class HandDescription:
    """Everything the generic pipeline needs to know about a hand.

    model: MJCF or URDF file; ``pkg:MODULE/relative/path`` names a file inside an
        installed package (located without importing it).
    controlled: actuator names in command order; a name that is a joint without an
        actuator (URDF) gets a position actuator (``kp``, N m/rad).
    joints: names the controlled joints are reported under (default: the actuator names).
    thumb, fingers: fingertip bodies; the fingers' pads oppose the thumb's.
    held: ctrl values of the other actuators (default: their qpos0 clipped to range).
    tip_sites: optional fingertip site per body (default: the farthest point of the
        body's collision geoms from its joint).
    flex_sign: +1 if a positive distal-joint angle flexes the finger (per body, default +1).
    axes: "xy" or "xyz". grasp: grasp file (relative paths: to the description file).
    remove: bodies (or world geoms) of the model file to delete, e.g. its own pen or table.
    rename: ``{old: new}`` names of model elements that clash with the scene's own.
    edit: a callable ``edit(spec: mujoco.MjSpec)`` run on the loaded model before the
        scene is added (packages only; not a TOML key).
    actuators: the hand's own actuator profiles besides ``stiff`` and ``asset``
        (``{name: jacctl_hands.mujoco.actuators.Profile}``; packages only, not a TOML key).
    scene: overrides of :data:`~jacctl_hands.mujoco.scene.DEFAULT_SCENE` (pen size, ...).
    search: overrides of :data:`SEARCH` (squeeze, tilt_deg, ...).
    gains: what ``recommended()`` returns (``{"controller.damped-pinv": {...}}``).
    grip_box: largest distance of any command from the grip (rad) the online loop allows
        (:attr:`jacctl.HandInfo.grip_box`); 0 = none.
    wrist: the wrist's actuators among ``controlled``; ``hand.fingers_only`` leaves them out
        and holds them at their grip command (docs/hands.md, fingers only).
    task: the old name of ``axes`` (keyword, attribute and TOML key), accepted for one
        release with the note ``hand.task`` gives.
    """

    name: str
    model: str
    controlled: list
    thumb: str
    fingers: list
    joints: list | None = None
    held: dict = field(default_factory=dict)
    tip_sites: dict = field(default_factory=dict)
    flex_sign: dict = field(default_factory=dict)
    kp: float = 5.0
    axes: str = "xyz"
    grasp: str = ""
    remove: list = field(default_factory=list)
    rename: dict = field(default_factory=dict)
    edit: Callable | None = None
    actuators: dict = field(default_factory=dict)
    scene: dict = field(default_factory=dict)
    search: dict = field(default_factory=dict)
    gains: dict = field(default_factory=dict)
    grip_box: float = 0.0
    wrist: list = field(default_factory=list)
    base: str = ""             # folder relative paths are resolved against

    @classmethod
    def from_toml(cls, path: str | Path) -> HandDescription:
        path = Path(path)
        try:
            d = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise JacctlError(f"hand description {path} does not exist") from None
        except tomllib.TOMLDecodeError as exc:
            raise JacctlError(f"hand description {path} is not valid TOML: {exc}") from None
        return cls.from_dict(d, base=str(path.parent.resolve()))

    @classmethod
    def from_dict(cls, d: dict, base: str = "") -> HandDescription:
        d = dict(d)
        if "task" in d:  # the old name of axes, one release
            task = d.pop("task")
            note_task("hand description key 'task'", f"axes = {task!r}")
            d.setdefault("axes", task)
        scene = dict(d.pop("scene", {}))
        for table, keys in (("pen", _PEN_KEYS), ("mount", _MOUNT_KEYS)):
            given = d.pop(table, {})
            check_keys(f"hand description [{table}]", given, keys)
            scene.update({keys[k]: v for k, v in given.items()})
        check_keys("hand description [scene]", scene, SCENE_KEYS)
        check_keys("hand description [search]", d.get("search", {}), SEARCH_KEYS)
        d["scene"] = scene
        known = {f.name for f in fields(cls)} - {"base"}
        check_keys("hand description", set(d) - {"base"}, known)
        missing = [k for k in ("name", "model", "controlled", "thumb", "fingers") if k not in d]
        if missing:
            raise JacctlError(f"hand description: missing keys {missing}")
        if d.get("axes") not in ("xy", "xyz", None):
            raise JacctlError(f"hand description: axes = {d['axes']!r}; use 'xy' or 'xyz'")
        odd = [w for w in d.get("wrist", []) if w not in d["controlled"]]
        if odd:
            raise JacctlError(f"hand description: wrist {odd} not among controlled")
        from ..mujoco.actuators import Profile

        odd = [k for k, v in d.get("actuators", {}).items() if not isinstance(v, Profile)]
        if odd:
            raise JacctlError(f"hand description: actuators {odd} are not actuator profiles "
                              "(jacctl_hands.mujoco.actuators.Profile; a hand package's key)")
        if base and not d.get("base"):
            d["base"] = base
        return cls(**d)

    def resolve(self, p: str) -> Path:
        if p.startswith("pkg:"):
            mod, _, rel = p[4:].partition("/")
            spec = importlib.util.find_spec(mod)
            if spec is None or not spec.submodule_search_locations:
                extra = {"aiowuji": "wuji", "orca_sim": "orca"}.get(mod)
                how = f"pip install 'jacctl[{extra}]'" if extra else f"pip install {mod}"
                raise JacctlError(f"hand {self.name!r} needs the package {mod!r} "
                                  f"for its model file {rel}: {how}")
            path = Path(list(spec.submodule_search_locations)[0]) / rel
        else:
            path = Path(p)
            if not path.is_absolute() and self.base:
                path = Path(self.base) / path
        if not path.exists():
            raise JacctlError(f"hand {self.name!r}: file {path} does not exist")
        return path

    def grasp_path(self) -> Path | None:
        if not self.grasp:
            return None
        path = Path(self.grasp)
        return path if path.is_absolute() or not self.base else Path(self.base) / path


# ``task``, the old name of ``axes``, for one release: the keyword ``HandDescription(...,
# task="xy")`` and the attribute ``desc.task`` (read and set) give the note hand.task
# gives. Not a field: ``fields``, ``asdict`` and ``replace`` know only ``axes``.
def _task(self) -> str:
    return self.axes


def _set_task(self, value: str) -> None:
    if value:
        note_task("hand description key 'task'", f"axes = {value!r}")
        self.axes = value


def _with_task(init):
    @functools.wraps(init)
    def __init__(self, *args, task: str = "", **kwargs):
        init(self, *args, **kwargs)
        _set_task(self, task)

    return __init__


HandDescription.task = property(_task, _set_task)
HandDescription.__init__ = _with_task(HandDescription.__init__)
