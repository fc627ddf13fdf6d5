"""The public hand-building API (jacctl_hands.api): checked description keys, model edits,
pads on primitive fingertips, the config base, hand.axes, grasp pictures, the package's
structure."""

from __future__ import annotations

import ast
import logging
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pytest
from jacctl_hands.api import (DescribedHand, DescribedHandConfig, HandDescription, MujocoHand,
                              Scene, build_spec, render_grasp)
from jacctl_hands.grasping.pads import find_pads

import jacctl
from jacctl import JacctlError, param

HANDS = Path(__file__).resolve().parents[1] / "hands" / "jacctl_hands"

# A three-finger hand of primitive geoms (one hinge per finger), inside a full scene file
# with its own floor, table and pen: the kind of file the TOML route must cope with.
FINGER = """
      <body name="{n}_base" pos="{pos}" euler="{euler}">
        <joint name="{n}_j0" type="hinge" axis="0 1 0" range="-0.5 1.5"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.04" size="0.008"/>
        <body name="{n}_tip" pos="0 0 -0.04">
          <joint name="{n}_j1" type="hinge" axis="0 1 0" range="-0.2 1.6"/>
          {tip}
        </body>
      </body>"""
TIPS = {
    "capsule": '<geom type="capsule" fromto="0 0 0 0 0 -0.03" size="0.007"/>',
    "box": '<geom type="box" pos="0 0 -0.015" size="0.007 0.007 0.015"/>',
    "sphere": '<geom type="sphere" pos="0 0 -0.012" size="0.01"/>',
}


def scene_xml(tip: str) -> str:
    fingers = "".join(FINGER.format(n=n, pos=pos, euler=eu, tip=TIPS[tip]) for n, pos, eu in [
        ("th", "-0.03 0 0", "0 0 180"), ("ix", "0.03 -0.015 0", "0 0 0"),
        ("mi", "0.03 0.015 0", "0 0 0")])
    acts = "".join(f'<position name="a_{n}{k}" joint="{n}_j{k}" kp="2" ctrlrange="-0.5 1.6"/>'
                   for n in ("th", "ix", "mi") for k in (0, 1))
    return f"""<mujoco model="prim">
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="table" pos="0 0 -0.2"><geom type="box" size="0.3 0.3 0.02"/></body>
    <body name="pen" pos="0.3 0 0.1"><freejoint/><geom name="pen" type="capsule"
        size="0.005 0.05"/></body>
    <body name="palm" pos="0 0 0.3"><geom type="box" size="0.05 0.04 0.01"/>{fingers}
    </body>
  </worldbody>
  <actuator>{acts}</actuator>
  <keyframe><key name="home" qpos="{' '.join(['0'] * 13)}"/></keyframe>
</mujoco>"""


def describe(tmp_path, tip="capsule", **extra) -> HandDescription:
    (tmp_path / "scene.xml").write_text(scene_xml(tip))
    d = dict(name="prim", model="scene.xml", thumb="th_tip", fingers=["ix_tip", "mi_tip"],
             controlled=[f"a_{n}{k}" for n in ("th", "ix", "mi") for k in (0, 1)],
             remove=["pen", "table"])
    d.update(extra)
    return HandDescription.from_dict(d, base=str(tmp_path))


@pytest.mark.parametrize("table,key", [("scene", "pen_radus"), ("search", "squeze"),
                                       ("pen", "diameter"), ("mount", "position")])
def test_unknown_keys_fail_in_one_line_naming_the_known_ones(tmp_path, table, key):
    with pytest.raises(JacctlError) as err:
        describe(tmp_path, **{table: {key: 1.0}})
    msg = str(err.value)
    assert "\n" not in msg and repr(key) in msg and "known:" in msg
    with pytest.raises(JacctlError, match="unknown keys \\['colour'\\]"):
        describe(tmp_path, colour="red")


def test_the_documented_keys_are_the_checked_ones():
    """Every key docs/new-hand.md's table lists is a key the description accepts."""
    from jacctl_hands.api import SCENE_KEYS, SEARCH_KEYS

    doc = (Path(__file__).resolve().parents[1] / "docs" / "new-hand.md").read_text()
    for k in [*SCENE_KEYS, *SEARCH_KEYS]:
        assert f"`{k}`" in doc, k


def test_a_full_scene_files_pen_and_table_are_removed(tmp_path):
    with pytest.raises(JacctlError, match="remove = \\['pen'\\]") as err:
        build_spec(describe(tmp_path, remove=[]))
    assert "rename" in str(err.value)
    m = build_spec(describe(tmp_path)).compile()
    assert m.body("pen").jntnum == 1 and m.nkey == 0  # the scene's own pen; keys dropped
    with pytest.raises(KeyError):
        m.body("table")
    m = build_spec(describe(tmp_path, remove=["table"], rename={"pen": "their_pen"})).compile()
    assert m.body("their_pen").id > 0 and m.body("pen").id != m.body("their_pen").id
    with pytest.raises(JacctlError, match="no body or geom"):
        build_spec(describe(tmp_path, remove=["pen", "nothing"]))


def test_a_package_edits_the_model_through_a_callable(tmp_path):
    seen = []

    def edit(spec: mujoco.MjSpec):
        seen.append(spec.body("palm").name)
        spec.delete(spec.body("pen"))
        spec.delete(spec.body("table"))

    m = build_spec(describe(tmp_path, remove=[], edit=edit)).compile()
    assert seen == ["palm"] and m.body("pen").jntnum == 1


@pytest.mark.parametrize("tip", sorted(TIPS))
def test_pads_are_found_on_primitive_fingertips(tmp_path, tip):
    S = Scene(describe(tmp_path, tip=tip))
    pads = find_pads(S)
    d = mujoco.MjData(S.m)
    mujoco.mj_kinematics(S.m, d)
    assert len(pads) == 3
    for p in pads:
        g = S.m.body_geomadr[p.body]
        # the pad lies on the geom's surface: the signed distance of the point is ~0
        pw = d.xpos[p.body] + d.xmat[p.body].reshape(3, 3) @ p.point
        R, c = d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g]
        local = R.T @ (pw - c)
        size = S.m.geom_size[g]
        if tip == "capsule":
            dist = np.linalg.norm(local[:2]) - size[0]
        elif tip == "box":
            dist = np.max(np.abs(local) - size)
        else:
            dist = np.linalg.norm(local) - size[0]
        assert abs(dist) < 1e-6, (tip, dist)
        assert np.linalg.norm(p.normal) == pytest.approx(1.0)


def test_a_missed_pad_says_to_set_tip_sites(tmp_path, monkeypatch):
    S = Scene(describe(tmp_path))
    monkeypatch.setattr(mujoco, "mju_rayGeom", lambda *a: -1.0)  # every ray misses
    with pytest.raises(JacctlError, match=r"\[tip_sites\] th_tip"):
        find_pads(S)


def test_mujoco_hands_require_their_config_base():
    """A Config that does not subclass the base is made one that does, once, with a
    DeprecationWarning (the previous release's docs showed a plain dataclass); a config
    of another class handed to the constructor is refused."""
    with pytest.warns(DeprecationWarning, match="class Config\\(DescribedHandConfig\\)"):
        class Loose(DescribedHand):
            @dataclass(frozen=True)
            class Config:
                axes: str = param("xy", "task axes")
                mine: int = param(3, "a field of its own", "[0, 9]")

    assert issubclass(Loose.Config, DescribedHandConfig)
    cfg = Loose.Config()
    assert (cfg.axes, cfg.mine, cfg.grip_box) == ("xy", 3, -1.0)
    assert Loose(cfg).axes == "xy"

    @dataclass(frozen=True)
    class Other:
        axes: str = "xyz"

    with pytest.raises(TypeError, match="MujocoHandConfig"):
        Loose(Other())
    with pytest.raises(JacctlError, match="no grasp maker"):
        MujocoHand.make_grasp(None)
    assert issubclass(DescribedHand.Config, DescribedHandConfig)


def test_hand_axes_and_the_deprecated_hand_task(caplog):
    pytest.importorskip("aiowuji")
    pm = jacctl.PluginManager()
    assert pm.build("hand", "wuji", {"axes": "xy"}).open(np.random.default_rng(0)).task_axes \
        == "xy"
    with caplog.at_level(logging.WARNING, logger="jacctl"):
        hand = pm.build("hand", "wuji", {"task": "xy"})
    assert hand.open(np.random.default_rng(0)).task_axes == "xy"
    notes = [r.getMessage() for r in caplog.records if "deprecated" in r.getMessage()]
    assert notes == ["jacctl: hand.task is deprecated, use hand.axes=xy"]
    assert jacctl.Hand.recommended(None) == {}


@pytest.mark.parametrize("hand", ["wuji", "shadow"])
def test_on_paper_the_axes_default_to_the_plane(hand):
    """An empty hand.axes is the surface's: xy on paper (the sheet holds the height, as in
    the paper), xyz in the air; an explicit one wins on either."""
    pytest.importorskip("aiowuji" if hand == "wuji" else "gymnasium_robotics")
    pm = jacctl.PluginManager()

    def axes(**cfg):
        return pm.build("hand", hand, cfg).open(np.random.default_rng(0)).task_axes

    assert axes() == "xyz" and axes(surface="paper") == "xy"
    assert axes(surface="paper", axes="xyz") == "xyz" and axes(axes="xy") == "xy"


def test_render_grasp_draws_two_views(tmp_path):
    pytest.importorskip("aiowuji")
    import cv2

    hand = jacctl.PluginManager().build("hand", "wuji", {})
    hand.open(np.random.default_rng(0))
    out = render_grasp(hand.model, hand.data, tmp_path / "g.png", size=160)
    img = cv2.imread(str(out))
    assert img.shape == (160, 320, 3)
    left, right = img[:, :160].astype(int), img[:, 160:].astype(int)
    assert np.abs(left - right).mean() > 5  # two different views
    with pytest.raises(JacctlError, match="PNG"):
        render_grasp(hand.model, hand.data, tmp_path / "g.jpg")


def _imports(path: Path) -> set[str]:
    """The modules a file imports from (absolute names; relative imports resolved)."""
    pkg = list(path.relative_to(HANDS.parent).with_suffix("").parts[:-1])
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = pkg[: len(pkg) - node.level + 1] if node.level else []
            out.add(".".join(base + ([node.module] if node.module else [])))
    return out


def test_the_hands_package_is_small_modules_with_one_way_dependencies():
    """hand folders (and the api) -> grasping -> mujoco -> helpers; no file over 400 lines."""
    layer = {"rotations": -1, "axes": -1, "moved": -1, "markers": 0, "mujoco": 1,
             "grasping": 2, "grasp": 4, "mjcf_hand": 4, "mujoco_hand": 4}  # old names
    for path in HANDS.rglob("*.py"):
        assert len(path.read_text().splitlines()) <= 400, path
        top = path.relative_to(HANDS).parts[0].removesuffix(".py")
        mine = layer.get(top, 3)  # 3: a hand folder, the api
        for mod in _imports(path):
            parts = mod.split(".")
            if parts[0] == "jacctl_hands" and len(parts) > 1 and parts[1] != top:
                assert layer.get(parts[1], 3) < mine, f"{path.relative_to(HANDS)} imports {mod}"


@pytest.mark.parametrize("args,msg", [
    (["--hand", "orca", "--out", "x.json"], "is not a MuJoCo hand"),
    (["--hand", "wuji"], "needs --out FILE"),
    (["--hand", "wuji", "--render", "x.jpg"], "PNG"),
])
def test_jacctl_grasp_user_errors_are_one_line(tmp_path, args, msg):
    pytest.importorskip("aiowuji")
    r = subprocess.run([sys.executable, "-m", "jacctl.cli", "grasp", *args], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120,
                       env={**os.environ, "HOME": str(tmp_path)})
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and msg in lines[0], r.stderr
