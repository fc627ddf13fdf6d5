"""The scene's view search on a hand nobody tuned it on: the Wuji Hand 2, left (a TOML
description and the grasp jacctl grasp made for it, tests/data/wuji_left). Its pen marker
goes on the shaft, facing sideways; seen 64.9 deg off its normal (the old limit) it
rendered dark and was never detected. And a scene with no view is refused in one line."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from jacctl import JacctlError, PluginManager

LEFT = Path(__file__).parent / "data" / "wuji_left"


@pytest.mark.slow
def test_a_hand_the_view_search_was_not_tuned_on_gets_a_view_the_sensor_uses():
    pytest.importorskip("cv2")
    from jacctl_hands.markers import geometry
    from test_scene_markers import first_frame

    cls = PluginManager().get("hand", "mjcf").factory
    hand = cls(cls.Config(description=str(LEFT / "hand.toml")))
    hand.open(np.random.default_rng(0))
    view = geometry(hand.model)["view"]
    assert view["ok"], view
    assert view["mount"].startswith("shaft") and view["view_angle_deg_max"] <= 50.0
    z, dets = first_frame(hand)
    assert {0, 1, 2, 10} <= set(dets), sorted(dets)
    assert np.linalg.norm(z - hand.true_tip()) < 1e-3


def test_a_scene_without_a_view_is_refused_in_one_line(monkeypatch):
    from jacctl_plugins.aruco import sensor as S

    view = {"ok": False, "tried": 432, "rejected": {"facing away": 198, "occluded": 234,
                                                    "marker size": 0}}
    monkeypatch.setattr(S, "model_geometry", lambda model: {"view": view})
    sensor = S.ArucoSensor(S.ArucoSensor.Config())
    with pytest.raises(JacctlError) as e:
        sensor._layout_mujoco(SimpleNamespace(model=None))
    msg = str(e.value)
    assert "\n" not in msg and "432 views tried: facing away 198, occluded 234" in msg
    assert "sensor.camera=NAME" in msg and "--sensor ground-truth" in msg
