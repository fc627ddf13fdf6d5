"""Every MuJoCo hand's scene carries the ArUco markers and a desk camera placed from the
scene (jacctl_hands.markers.add_scene_markers): the geometry is there, visual only, the
view passed its occlusion test, and the aruco sensor sees the pen and the board in the
first rendered frame with the tip within a millimetre of the truth."""

from pathlib import Path

import mujoco
import numpy as np
import pytest
from jacctl_hands.markers import geometry, tip_sigma
from jacctl_plugins.aruco import ArucoSensor

from jacctl import PluginManager

pytestmark = pytest.mark.slow

EXAMPLE = Path(__file__).parents[1] / "examples" / "jacctl-hand-example" / "jacctl_hand_example"

#: every registered MuJoCo hand, with the settings it needs to open
HANDS = {
    "shadow": {},
    "wuji": {},
    "orca-sim": {},
    "mjcf": {"description": str(EXAMPLE / "hand.toml"), "grasp": str(EXAMPLE / "grasp.json")},
}


def open_hand(name, **cfg):
    from jacctl_hands.mujoco import MujocoHand

    cls = PluginManager().get("hand", name).factory
    assert issubclass(cls, MujocoHand)
    hand = cls(cls.Config(**{**HANDS[name], **cfg}))
    hand.open(np.random.default_rng(0))
    return hand


def test_every_mujoco_hand_is_listed():
    """A new MuJoCo hand plugin joins HANDS (and so these tests)."""
    from jacctl_hands.mujoco import MujocoHand

    found = {n for n, p in PluginManager().all()["hand"].items()
             if issubclass(p.factory, MujocoHand)}
    assert found - {"example-wuji"} <= set(HANDS), found


def first_frame(hand):
    """The aruco sensor's tip and detected marker ids in the first rendered frame of
    ``hand``'s scene (the sensor opened and closed around it)."""
    sensor = ArucoSensor(ArucoSensor.Config(paper_frames=1))
    sensor.open(hand, np.random.default_rng(0))
    try:
        _, img = sensor.source.grab()
        z, dets, _ = sensor.measure(img)
    finally:
        sensor.close()
    return z, dets


@pytest.mark.parametrize("name", sorted(HANDS))
def test_scene_has_markers_and_the_camera_sees_pen_and_board(name):
    pytest.importorskip("cv2")
    hand = open_hand(name)
    m = hand.model
    g = geometry(m)
    assert g is not None, "no marker geometry"
    assert g["view"]["ok"], g["view"]
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, g["camera"]["name"]) >= 0
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)
           for n in ("aruco_desk0", "aruco_desk1", "aruco_desk2", "aruco_pen", "aruco_pen_stem")]
    assert min(ids) >= 0
    assert (m.geom_contype[ids] == 0).all() and (m.geom_conaffinity[ids] == 0).all()
    z, dets = first_frame(hand)
    assert {0, 1, 2, 10} <= set(dets), sorted(dets)
    err = np.linalg.norm(z - hand.true_tip()) * 1e3
    assert err < 1.0, f"{name}: first-frame tip error {err:.2f} mm"


@pytest.mark.parametrize("name", ["wuji", "orca-sim"])
def test_markers_leave_the_physics_unchanged(name):
    """Visual-only markers (no mass, no contacts): the same states, bit for bit."""
    runs = []
    for markers in (False, True):
        hand = open_hand(name, markers=markers)
        hand.advance(0.5)
        runs.append(hand.data.qpos.copy())
    np.testing.assert_array_equal(runs[0], runs[1])


def test_tip_sigma_matches_a_monte_carlo_pose_fit():
    """The predicted tip scatter that ranks the views is that of real PnP fits of noisy
    corners (the same marker, camera and lever), within 25 %."""
    import cv2

    f, size, lever = 870.0, 0.03, np.array([0.0, 0.0, -0.14])
    K = np.array([[f, 0, 0], [0, f, 0], [0, 0, 1.0]])
    cam = np.array([0.0, -0.25, 0.3])
    v = cam / np.linalg.norm(cam)
    x = np.cross([0.0, 0.0, 1.0], v)
    x /= np.linalg.norm(x)
    R_wc = np.column_stack([x, -np.cross(v, x), -v])
    Rm, pm = np.eye(3), np.zeros(3)
    want = tip_sigma(R_wc, cam, Rm[None], pm[None], lever, size, f, 0.3)[0]
    h = size / 2
    obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]])
    uv = (obj - cam) @ R_wc
    uv = f * uv[:, :2] / uv[:, 2:]
    rng = np.random.default_rng(0)
    tips = []
    for _ in range(400):
        ok, rv, t = cv2.solvePnP(obj, uv + rng.normal(0, 0.3, uv.shape), K, None,
                                 flags=cv2.SOLVEPNP_IPPE_SQUARE)
        R = cv2.Rodrigues(rv)[0]
        tips.append(R_wc @ (R @ lever + t.ravel()) + cam)  # camera -> world
    tips = np.array(tips)
    got = np.sqrt(tips[:, 0].var() + tips[:, 1].var())
    assert abs(got / want - 1) < 0.25, (got, want)
