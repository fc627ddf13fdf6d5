"""What moved the pen: ``in_hand_share`` and ``motion_share`` (jacctl_hands.mujoco.inhand)."""

import mujoco
import numpy as np
import pytest

import jacctl
from jacctl_hands.mujoco.inhand import InHandMeter, MotionShare, joint_group, palm_body

# a "wrist" hinge carries a palm; a "finger" slide moves the tip relative to the palm
ARM = """
<mujoco>
  <worldbody>
    <body name="forearm" pos="0 0 0.3">
      <body name="palm">
        <joint name="WRJ0" type="hinge" axis="0 1 0"/>
        <geom type="box" size="0.02 0.02 0.02"/>
        <body name="finger" pos="0 0 -0.1">
          <joint name="FFJ3" type="slide" axis="1 0 0"/>
          <geom type="sphere" size="0.005"/>
          <site name="pen_tip"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="A_WRJ0" joint="WRJ0"/>
    <position name="A_FFJ3" joint="FFJ3"/>
  </actuator>
</mujoco>
"""


def _share(wrist_amp, finger_amp, steps=200):
    m = mujoco.MjModel.from_xml_string(ARM)
    d = mujoco.MjData(m)
    palm = palm_body(m, [0, 1], wrist={0})
    assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, palm) == "palm"
    meter = InHandMeter(palm, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "pen_tip"))
    mujoco.mj_kinematics(m, d)
    meter.start(d)
    for k in range(steps):
        s = np.sin(2 * np.pi * k / steps)
        d.qpos[:] = [wrist_amp * s, finger_amp * np.cos(2 * np.pi * k / steps)]
        mujoco.mj_kinematics(m, d)
        meter.add(d)
    return meter.summary("palm")


def test_share_is_one_when_the_wrist_is_held():
    s = _share(wrist_amp=0.0, finger_amp=0.003)
    assert s["in_hand_share"] == pytest.approx(1.0)
    assert s["in_hand"]["rigid_rms_mm"] == 0.0
    # the finger's 3 mm cosine: rms 3 / sqrt(2) mm in x
    assert s["in_hand"]["in_hand_rms_mm"] == pytest.approx(3 / 2 ** 0.5, rel=0.02)


def test_share_drops_when_the_wrist_moves_the_tip():
    # wrist 0.03 rad at 0.1 m = 3 mm of tip path, finger 1 mm: share ~ 1 / (1 + 9)
    s = _share(wrist_amp=0.03, finger_amp=0.001)
    assert 0.05 < s["in_hand_share"] < 0.2
    # wrist alone: nothing moves relative to the palm
    assert _share(wrist_amp=0.03, finger_amp=0.0)["in_hand_share"] == pytest.approx(0, abs=1e-6)


def test_joint_groups_from_the_hands_joint_names():
    names = ["WRJ1", "THJ4", "FFJ3", "MFJ1", "RFJ2", "LFJ5", "thumb_cmc_flex", "index_pip",
             "middle_mcp_abd", "pinky_abd", "wrist", "elbow"]
    assert [joint_group(n) for n in names] == [
        "wrist", "thumb", "index", "middle", "ring", "little", "thumb", "index", "middle",
        "little", "wrist", "other"]


def test_motion_share_weights_each_group_by_the_tip_motion_it_commands():
    ms = MotionShare(["WRJ1", "FFJ3", "THJ4"])
    J = np.array([[0.2, 0.0, 0.05], [0.0, 0.01, 0.0]])
    q = np.zeros(3)
    ms.add(1, J, q)  # excitation: not counted, but sets the previous command
    for _ in range(10):
        q = q + np.array([1e-3, 1e-3, 1e-3])
        ms.add(2, J, q)
    share = ms.summary()["motion_share"]
    assert share == pytest.approx({"wrist": 0.04 / 0.0426, "index": 0.0001 / 0.0426,
                                   "thumb": 0.0025 / 0.0426}, abs=1e-4)


@pytest.mark.slow
@pytest.mark.parametrize("hand", ["wuji", "orca-sim"])
def test_a_hand_without_a_controlled_wrist_writes_in_the_hand(hand, tmp_path, monkeypatch):
    pytest.importorskip({"wuji": "aiowuji", "orca-sim": "orca_sim"}[hand])
    monkeypatch.setenv("HOME", str(tmp_path / "home"))  # wuji-sdk writes under ~/.wuji
    res = jacctl.run(hand=hand, seed=0, duration=4, out=tmp_path / "r", figures=False)
    s = res.summary
    assert s["in_hand_share"] >= 0.95
    assert s["in_hand"]["in_hand_rms_mm"] > 0.1
    assert "wrist" not in s["motion_share"]
    assert sum(s["motion_share"].values()) == pytest.approx(1, abs=1e-3)


@pytest.mark.slow
def test_the_wrist_assisted_shadow_hand_moves_the_pen_with_its_wrist(tmp_path):
    res = jacctl.run(hand="shadow", seed=0, duration=6, out=tmp_path / "r",
                     set={"hand": {"markers": False, "fingers_only": False}}, figures=False)
    s = res.summary
    assert s["in_hand"]["palm_body"] == "robot0:palm"
    assert s["in_hand_share"] < 0.5
    assert s["motion_share"]["wrist"] > 0.5


@pytest.mark.slow
def test_the_fingers_only_shadow_hand_holds_its_wrist_and_writes_in_the_hand(tmp_path):
    res = jacctl.run(hand="shadow", seed=0, duration=4, out=tmp_path / "r", figures=False,
                     set={"hand": {"markers": False, "fingers_only": True}})
    s = res.summary
    assert s["in_hand_share"] >= 0.95
    assert s["in_hand"]["rigid_rms_mm"] < 0.1 < s["in_hand"]["in_hand_rms_mm"]
    assert "wrist" not in s["motion_share"]
