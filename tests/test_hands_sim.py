"""The simulated Wuji Hand 2 and ORCA hands, the generic grasp pipeline and the TOML hand."""

import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from jacctl_hands import api as G

import jacctl

ROOT = Path(__file__).resolve().parents[1]
HANDS = ROOT / "hands" / "jacctl_hands"
DATA = {"wuji": HANDS / "wuji" / "grasp.json", "orca-sim": HANDS / "orca_sim" / "grasp.json"}

pytest.importorskip("aiowuji")


@pytest.fixture(autouse=True)
def _home(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path / "home"))  # wuji-sdk writes under ~/.wuji


def _hand(name, **cfg):
    pm = jacctl.PluginManager()
    return pm.build("hand", name, cfg)


def test_wuji_model_loads_with_its_twelve_joints():
    from jacctl_hands.wuji import JOINTS

    hand = _hand("wuji")
    info = hand.open(np.random.default_rng(0))
    assert info.joints == JOINTS and info.n == 12 and info.task_axes == "xyz"
    assert info.grip_poses.shape == (6, 12)
    assert hand.model.opt.integrator == 0  # Euler: the control callback never runs mid-step
    assert hand.pen_held()


def test_orca_sim_uses_the_hardware_drivers_joint_names_and_order():
    pytest.importorskip("orca_sim", reason="orca-sim not installed")
    from jacctl_hands.orca import WRITING_JOINTS
    from jacctl_hands.orca_sim import WRITING_JOINTS as SIM

    assert SIM == WRITING_JOINTS
    hand = _hand("orca-sim")
    info = hand.open(np.random.default_rng(0))
    assert info.joints == WRITING_JOINTS and info.task_axes == "xy"
    # wrist, ring and pinky are not commanded
    held = {hand.model.actuator(i).name for i in range(hand.model.nu)} - {
        hand.model.actuator(i).name for i in hand.ids}
    assert {"right_wrist_actuator", "right_ring_mcp_actuator",
            "right_pinky_pip_actuator"} <= held


@pytest.mark.parametrize("name", ["wuji", "orca-sim"])
def test_packaged_grasp_revalidates(name):
    """The shipped grasp holds after settling and through the excitation sweep."""
    if name == "orca-sim":
        pytest.importorskip("orca_sim")
    hand = _hand(name)
    desc = hand.description()
    dj = json.loads(DATA[name].read_text())
    assert dj["controlled"] == desc.controlled
    rep = G.validate(G.Scene(desc, dj["scene"]), dj, quick=True, circle_s=0)
    assert rep["hold"]["held"] and rep["hold"]["drift_mm"] < 1.0, rep
    sweep = rep["sweep"][0]
    assert sweep["held"] and sweep["steps_without_full_grip"] < 45, rep


def test_description_round_trips_through_toml(tmp_path):
    p = tmp_path / "h.toml"
    p.write_text('name = "x"\nmodel = "m.xml"\ncontrolled = ["a"]\nthumb = "t"\n'
                 'fingers = ["f"]\n[pen]\nradius = 0.005\ntip_offset = 0.07\n'
                 '[mount]\npos = [0, 0, 0.2]\n')
    d = G.HandDescription.from_toml(p)
    assert d.scene == {"pen_radius": 0.005, "tip_offset": 0.07, "mount_pos": [0, 0, 0.2]}
    assert d.base == str(tmp_path)
    p.write_text('name = "x"\nmodel = "m.xml"\n')
    with pytest.raises(jacctl.JacctlError, match="missing keys"):
        G.HandDescription.from_toml(p)


def _wuji_toml(tmp_path, grasp):
    from jacctl_hands.wuji import DESCRIPTION

    lines = ['name = "toml-wuji"', f'model = "{DESCRIPTION["model"]}"',
             f"controlled = {json.dumps(DESCRIPTION['controlled'])}",
             f'thumb = "{DESCRIPTION["thumb"]}"', f"fingers = {json.dumps(DESCRIPTION['fingers'])}",
             'axes = "xyz"', f'grasp = "{grasp}"', "[held]"]
    lines += [f'{k} = {v}' for k, v in DESCRIPTION["held"].items()]
    lines += ["[tip_sites]"] + [f'{k} = "{v}"' for k, v in DESCRIPTION["tip_sites"].items()]
    lines += ["[scene]"] + [f"{k} = {v}" for k, v in DESCRIPTION["scene"].items()]
    lines += ["[search]", "max_dq = 0.04"]
    p = tmp_path / "hand.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


@pytest.mark.slow
def test_a_toml_described_hand_opens_and_runs(tmp_path):
    toml = _wuji_toml(tmp_path, DATA["wuji"])
    res = jacctl.run(hand="mjcf", seed=0, duration=5, out=tmp_path / "r",
                     set={"hand": {"description": str(toml)}})
    assert res.summary["status"] == "completed", res.summary["reason"]
    assert res.outcome.info.n == 12


def test_mjcf_hand_without_grasp_file_says_how_to_make_one(tmp_path):
    toml = _wuji_toml(tmp_path, tmp_path / "missing.json")
    with pytest.raises(jacctl.JacctlError, match="jacctl grasp"):
        jacctl.run(hand="mjcf", duration=1, out=tmp_path / "r",
                   set={"hand": {"description": str(toml)}})


def test_grip_box_comes_from_the_hand_config():
    hand = _hand("wuji", grip_box=0.1)
    info = hand.open(np.random.default_rng(0))
    assert info.grip_box.shape == (12,) and np.all(info.grip_box == 0.1)
    assert _hand("wuji").open(np.random.default_rng(0)).grip_box is None  # description: none


# ---------------------------------------------------------------------------- slow
# issue 3's check, on two of its five seeds; bench/seeds.py --hand wuji --seeds 0-4 measured
# 5/5 completed, rmse_xyz_mm 0.12-0.14 (docs/hands.md), so 0.3 leaves margin and still fails
# on a run that loses the grasp or tracks with a poor Jacobian.
@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 2])
def test_wuji_writes_a_circle(seed, tmp_path):
    res = jacctl.run(hand="wuji", task="circle", seed=seed, out=tmp_path / "r", figures=False)
    s = res.summary
    assert s["status"] == "completed", s["reason"]
    assert s["metrics"]["rmse_xyz_mm"] <= 0.3, s["metrics"]


# orca-sim over the full 90 s circle (issue 10): with the pen squeezed 8 N per contact the
# index keeps it, and bench/seeds.py --hand orca-sim --seeds 0-5 completed 6/6 at mean_xy
# 0.071-0.083 mm (2 N: 4/6, the index lost the pen and the plant changed under the estimator).
@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 3])
def test_orca_sim_writes_a_circle(seed, tmp_path):
    pytest.importorskip("orca_sim", reason="orca-sim not installed")
    res = jacctl.run(hand="orca-sim", task="circle", seed=seed, out=tmp_path / "r",
                     figures=False)
    s = res.summary
    assert s["status"] == "completed", s["reason"]
    assert s["tracking_s"] >= 89.9, s["tracking_s"]
    assert s["metrics"]["mean_xy_mm"] <= 0.3, s["metrics"]


def _jacctl(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "jacctl.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


@pytest.mark.slow
def test_jacctl_grasp_makes_a_grasp_a_toml_hand_runs_with(tmp_path):
    toml = _wuji_toml(tmp_path, tmp_path / "made.json")
    r = _jacctl("grasp", "--hand", "mjcf", "--set", f"hand.description={toml}",
                "--out", str(tmp_path / "made.json"), "--squeeze", "2")
    assert (tmp_path / "made.json").exists(), r.stderr
    dj = json.loads((tmp_path / "made.json").read_text())
    assert dj["validation"]["hold"]["held"]
    res = jacctl.run(hand="mjcf", seed=0, duration=20, out=tmp_path / "r",
                     set={"hand": {"description": str(toml)}})
    assert res.summary["status"] == "completed", res.summary["reason"]


def test_idealisation_overrides_reach_the_model():
    from jacctl_hands.shadow import ShadowHand

    base = ShadowHand(ShadowHand.Config(markers=False))
    base.open(np.random.default_rng(0))
    h = ShadowHand(ShadowHand.Config(markers=False, sim_noslip=0, sim_cone="pyramidal",
                                     sim_servo_scale=0.25, sim_pen_friction=0.7))
    h.open(np.random.default_rng(0))
    assert base.model.opt.noslip_iterations > 0 and h.model.opt.noslip_iterations == 0
    assert int(h.model.opt.cone) == int(mujoco.mjtCone.mjCONE_PYRAMIDAL)
    i = h.ids[0]
    assert h.model.actuator_gainprm[i, 0] == pytest.approx(0.25 * base.model.actuator_gainprm[i, 0])
    assert h.model.actuator_biasprm[i, 1] == pytest.approx(0.25 * base.model.actuator_biasprm[i, 1])
    pen = h.model.geom_bodyid == h.pen_body
    assert np.all(h.model.geom_friction[pen, 0] == 0.7)
    assert not np.all(base.model.geom_friction[pen, 0] == 0.7)


def test_check_measures_motion_from_where_the_squeezed_joints_sit():
    """A gripping hand's joints sit off their grip command by the squeeze (by design); the
    check reports that offset and judges each move from it: Wuji's thumb_mcp sits 0.03 rad
    short of its command, more than the tolerance, and still follows and passes."""
    from click.testing import CliRunner

    from jacctl.check import check

    res = CliRunner().invoke(check, ["--hand", "wuji", "--step", "0"])
    rows = {line.split()[0]: line.split() for line in res.output.splitlines()
            if line.startswith(("thumb_", "index_", "middle_"))}
    at_grip, err, verdict = (float(rows["thumb_mcp"][2]), float(rows["thumb_mcp"][5]),
                             rows["thumb_mcp"][-1])
    assert abs(at_grip) > 0.02 and abs(err) <= 0.02 and verdict == "ok", res.output


def _pen_hand(dead: bool):
    """``fakes.LinearHand``'s joints (grip command 0, range +-1: the check moves them +),
    joint 0 commanded into a pen that holds it at +0.025 (it reads at least that) and,
    with ``dead``, joint 1 never moving from +0.04 (a dead servo that happens to sit 0.04
    above its grip command, 0.01 from the check's target)."""
    from fakes import LinearHand

    class PenHand(LinearHand):
        def read(self):
            q = self.q.copy()
            q[0] = max(q[0], 0.025)
            if dead:
                q[1] = 0.04
            return q, np.zeros_like(q)

    return PenHand()


@pytest.mark.parametrize("dead", [False, True])
def test_check_passes_a_joint_that_unloads_and_fails_a_dead_one(dead):
    """A joint squeezed into the pen moves off it to its command (the move releases the
    load: read at the command, not at the command plus the grip's offset) and passes; a
    dead joint whose offset puts it near the target does not pass."""
    from jacctl.check import run_check

    hand = _pen_hand(dead)
    hand.open(np.random.default_rng(0))
    ok, rows = run_check(hand, amplitude=0.05, tolerance=0.02, settle_s=0.2,
                         echo=lambda s: None)
    by = {r["joint"]: r for r in rows}
    assert by["j0"]["at_grip"] == pytest.approx(0.025)  # squeezed 0.025 into the pen
    assert by["j0"]["passed"] and abs(by["j0"]["error"]) < 1e-9  # at its command once off
    assert by["j1"]["passed"] is (not dead)
    assert ok is (not dead)
