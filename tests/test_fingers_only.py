"""Fingers only (hand.fingers_only): the wrist held, a grasp for the finger joints (issue 11)."""

import json
import logging
from pathlib import Path

import numpy as np
import pytest

import jacctl
from jacctl_hands.grasping.fingers import with_controlled
from jacctl_hands.grasping.validate import validate
from jacctl_hands.shadow.grasp import ShadowScene

SHADOW = Path(__file__).resolve().parents[1] / "hands" / "jacctl_hands" / "shadow"
WRIST = ["robot0:A_WRJ1", "robot0:A_WRJ0"]


@pytest.fixture(autouse=True)
def _home(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path / "home"))  # wuji-sdk writes under ~/.wuji


def _hand(name, **cfg):
    return jacctl.PluginManager().build("hand", name, cfg)


def test_fingers_only_shadow_is_the_default_and_wrist_assisted_an_option():
    info = _hand("shadow", fingers_only=False, markers=False).open(np.random.default_rng(0))
    assert info.n == 13 and info.joints[:2] == ("WRJ1", "WRJ0")
    info = _hand("shadow", markers=False).open(np.random.default_rng(0))
    assert info.n == 11


def test_fingers_only_shadow_controls_the_fingers_and_holds_the_wrist():
    hand = _hand("shadow", markers=False)
    info = hand.open(np.random.default_rng(0))
    assert info.n == 11 and not any(j.startswith("WR") for j in info.joints)
    grasp = json.loads((SHADOW / "grasp_fingers.json").read_text())
    wrist = [hand.model.actuator(n).id for n in WRIST]
    hand.command(info.q_grip + 0.01)
    hand.advance(0.5)
    assert np.allclose(hand.data.ctrl[wrist], np.asarray(grasp["ctrl"])[wrist])
    f = grasp["fingers_only"]
    assert len(f["singular_values_mm_per_rad"]) == 3 and len(f["reach_box_mm"]) == 2
    assert f["circle_radius_mm"] >= 2.0  # a circle at least 4 mm across


@pytest.mark.parametrize("fingers, other, only", [
    (True, "grasp.json", "only in the file: ['robot0:A_WRJ1', 'robot0:A_WRJ0']"),
    (False, "grasp_fingers.json", "only in the hand: ['robot0:A_WRJ1', 'robot0:A_WRJ0']")])
def test_a_grasp_for_the_other_joint_set_fails_before_the_hand_moves(fingers, other, only,
                                                                      tmp_path):
    with pytest.raises(jacctl.JacctlError) as exc:
        jacctl.run(hand="shadow", duration=1, out=tmp_path / "r",
                   set={"hand": {"fingers_only": fingers, "grasp": str(SHADOW / other)}})
    msg = str(exc.value)
    assert only in msg and "\n" not in msg
    assert not (tmp_path / "r" / "steps.csv").exists()


def test_fingers_only_on_a_hand_without_a_wrist_says_so_and_changes_nothing(caplog):
    pytest.importorskip("aiowuji")
    with caplog.at_level(logging.WARNING, logger="jacctl"):
        info = _hand("wuji", fingers_only=True).open(np.random.default_rng(0))
    assert info.n == 12
    notes = [r.getMessage() for r in caplog.records if "fingers_only" in r.getMessage()]
    assert len(notes) == 1 and "no wrist" in notes[0]


def test_the_fingers_only_grasp_holds_under_the_validation():
    dj = json.loads((SHADOW / "grasp_fingers.json").read_text())
    assert dj["controlled"] == [n for n in json.loads((SHADOW / "grasp.json").read_text())
                                ["controlled"] if n not in WRIST]
    S = with_controlled(ShadowScene(dj["scene"], "xyz"), dj["controlled"])
    rep = validate(S, dj, quick=True, circle_s=0)
    assert rep["hold"]["held"] and rep["hold"]["drift_mm"] < 1.0, rep
    assert rep["sweep"][0]["held"] and rep["sweep"][0]["steps_without_full_grip"] < 45, rep
    # the poses are sized from the reach box, so the excitation covers a writing area
    # (letters are placed in the box it covered): 7.2 x 5.1 mm with the shipped file
    assert dj["fingers_only"]["poses"]["fraction"] >= 0.25
    assert min(rep["sweep"][0]["reach_mm"][:2]) >= 4.0, rep["sweep"]


def test_reach_poses_ask_a_fraction_of_the_reach_on_each_side():
    from jacctl_hands.grasping.poses import reach_poses

    rng = np.random.default_rng(0)
    J, q0 = rng.normal(size=(3, 5)), rng.normal(size=5)
    reach = {"+x": 3.0, "-x": 12.0, "+y": 5.0, "-y": 4.0}
    dx = 1e3 * (J @ (reach_poses(J, q0, reach, 0.5, z=0.0005) - q0).T).T   # mm
    np.testing.assert_allclose(dx[:4], [[1.5, 0, 0.5], [0, 2.5, -0.5], [-6, 0, 0.5],
                                        [0, -2, -0.5]], atol=1e-9)
    np.testing.assert_allclose(dx[4], [1.5 / np.sqrt(2), 2.5 / np.sqrt(2), 0], atol=1e-9)
    np.testing.assert_allclose(dx[5], [-6 / np.sqrt(2), -2 / np.sqrt(2), 0], atol=1e-9)


@pytest.mark.slow
def test_fingers_only_shadow_writes_the_circle_in_the_hand(tmp_path):
    res = jacctl.run(hand="shadow", seed=5, out=tmp_path / "r", figures=False,
                     set={"hand": {"markers": False, "fingers_only": True}})
    s = res.summary
    assert s["status"] == "completed", s["reason"]
    assert s["in_hand_share"] >= 0.95
    assert s["metrics"]["mean_xy_mm"] <= 0.3 and s["metrics"]["rmse_xyz_mm"] <= 0.5
    assert "wrist" not in s["motion_share"]


def _orca_with_wrist(fingers_only):
    """orca-sim described with its wrist among the controlled joints (``wrist`` key)."""
    pytest.importorskip("orca_sim")
    from dataclasses import dataclass

    from jacctl_hands.api import PackagedHand
    from jacctl_hands.orca_sim import DESCRIPTION as ORCA
    from jacctl_hands.orca_sim import OrcaSimHand

    class OrcaWithWrist(PackagedHand):
        plugin_name = "orca-wrist"
        DESCRIPTION = dict(ORCA, controlled=ORCA["controlled"] + ["right_wrist_actuator"],
                           joints=ORCA["joints"] + ["wrist"], wrist=["right_wrist_actuator"])

        @dataclass(frozen=True)
        class Config(OrcaSimHand.Config):
            pass

    return OrcaWithWrist(OrcaWithWrist.Config(fingers_only=fingers_only))


def test_a_described_hand_with_a_wrist_leaves_it_out_when_fingers_only():
    from jacctl_hands.orca_sim import DESCRIPTION

    hand = _orca_with_wrist(True)
    assert hand.wrist() == ["right_wrist_actuator"]
    info = hand.open(np.random.default_rng(0))  # orca-sim's grasp: the 10 finger joints
    assert list(info.joints) == DESCRIPTION["joints"]
    with pytest.raises(jacctl.JacctlError, match=r"only in the hand: \['right_wrist_actuator'\]"):
        _orca_with_wrist(False).open(np.random.default_rng(0))
