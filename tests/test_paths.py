"""Path tasks: constant speed, continuity, feedforward, placement against a reach box."""

import numpy as np
import pytest
from jacctl_tasks.paths import (
    Arc,
    Cubic,
    Drawing,
    Line,
    PathConfig,
    PathTask,
    Stroke,
    Trajectory,
    place,
)
from jacctl_tasks.shapes import FlowerTask, HeartTask, StarTask

import jacctl

V = 0.001
X0 = np.array([0.01, -0.02, 0.05])


def _strokes():
    """Two strokes: a smooth cubic into an arc with a corner into a line; then a line."""
    s1 = Stroke([Cubic((0, 0), (0.002, 0.002), (0.004, -0.002), (0.006, 0)),
                 Arc.circle((0.006, 0.002), 0.002, -np.pi / 2, np.pi / 2),
                 Line((0.006, 0.004), (0.0, 0.004))], "a")
    s2 = Stroke([Line((0.0, 0.006), (0.006, 0.006))], "b")
    return [s1, s2]


def _traj(**kw):
    return Trajectory(_strokes(), X0[:2], X0[2], V, **kw)


def _dense(tr, dt=1e-3):
    t = np.arange(0.0, tr.duration, dt)
    return (t, *tr.sample(t))


def test_speed_is_constant_between_ramps():
    tr = _traj()
    t, _x, v = _dense(tr)
    sp = np.linalg.norm(v, axis=1)
    assert sp.max() <= V * (1 + 1e-9)
    cruise = np.zeros(len(t), bool)
    for a, b in tr.cruise:
        cruise |= (t >= a) & (t <= b)
    assert cruise.mean() > 0.6  # most of the run is at full speed
    assert np.abs(sp[cruise] - V).max() < 1e-9 * V
    # the position itself advances at the speed: path length covered per time
    for a, b in tr.cruise:
        tt = np.linspace(a, b, 4001)
        xx, _ = tr.sample(tt)
        covered = np.linalg.norm(np.diff(xx, axis=0), axis=1).sum()
        assert covered / (b - a) == pytest.approx(V, rel=2e-3)


def test_reference_is_continuous_and_xdot_is_its_derivative():
    tr = _traj()
    t, x, v = _dense(tr)
    step = np.linalg.norm(np.diff(x, axis=0), axis=1)
    assert step.max() <= V * 1e-3 * (1 + 1e-6)  # never faster than the speed: no jumps
    num = np.gradient(x, t, axis=0)
    assert np.linalg.norm(num[1:-1] - v[1:-1], axis=1).max() < 0.01 * V
    dv = np.linalg.norm(np.diff(v, axis=0), axis=1)
    assert dv.max() < 0.02 * V  # velocity continuous too (ramped at corners)


def test_starts_at_the_tip_ramps_and_keeps_z():
    tr = _traj()
    x, v = tr.reference(0.0)
    np.testing.assert_allclose(x, X0, atol=1e-12)
    assert np.linalg.norm(v) == pytest.approx(0.0, abs=1e-12)
    _, v_end = tr.reference(tr.duration)
    assert np.linalg.norm(v_end) < 1e-9
    _t, xs, vs = _dense(tr, 0.05)
    np.testing.assert_allclose(xs[:, 2], X0[2])
    assert np.all(vs[:, 2] == 0)
    # after the end the reference holds at the last point
    np.testing.assert_allclose(tr.reference(tr.duration + 5)[0], tr.reference(tr.duration)[0])


def test_travel_pieces_join_strokes():
    tr = _traj()
    kinds = [(p.draw, p.label) for p in tr.pieces]
    assert kinds == [(False, None), (True, "a"), (False, None), (True, "b")]  # lead-in first
    mask = tr.drawing_mask(np.array([tr.pieces[2].t0 + 0.1, tr.pieces[3].t0 + 0.1]))
    assert list(mask) == [False, True]
    for a, b in zip(tr.pieces[:-1], tr.pieces[1:]):
        assert b.t0 == pytest.approx(a.t1, abs=1e-6)


def test_corner_slows_to_a_stop():
    tr = _traj()
    # the cubic ends heading 45 degrees up, the arc starts heading along +x: a corner
    _t, x, v = _dense(tr)
    i = np.argmin(np.linalg.norm(x[:, :2] - (0.006, 0.0), axis=1))
    assert np.linalg.norm(v[i]) < 0.05 * V
    # the arc -> line joint is smooth (both head along -x): no stop there
    j = np.argmin(np.linalg.norm(x[:, :2] - (0.006, 0.004), axis=1))
    assert np.linalg.norm(v[j]) == pytest.approx(V)


def test_ramp_zero_means_constant_speed_throughout():
    tr = _traj(ramp=0.0)
    _, _, v = _dense(tr)
    assert np.allclose(np.linalg.norm(v, axis=1), V)


class _Task(PathTask):
    def drawing(self):
        return Drawing([_strokes()])


def _reach(lo, hi, z=0.05):
    return np.array([[lo[0], lo[1], z - 0.001], [hi[0], hi[1], z + 0.001]])


def test_centred_in_a_reach_box_that_fits():
    task = _Task(PathConfig())
    reach = _reach((0.0, 0.0), (0.02, 0.02))
    task.reset(X0, reach)
    x, _ = task.reference(0.0)
    np.testing.assert_allclose(x, X0)  # still starts at the tip, then travels
    drawn = [p for p in task.trajectory.pieces if p.draw]
    t = np.linspace(drawn[0].t0, drawn[-1].t1, 3000)
    xs, _ = task.trajectory.sample(t)
    lo, hi = xs[:, :2].min(0), xs[:, :2].max(0)
    np.testing.assert_allclose((lo + hi) / 2, (0.01, 0.01), atol=2e-5)
    assert task.placement["scale"] == 1.0


def test_refuses_a_box_too_small_with_one_line():
    task = _Task(PathConfig(fit="refuse"))
    with pytest.raises(jacctl.JacctlError) as ei:
        task.reset(X0, _reach((0.0, 0.0), (0.004, 0.02)))
    msg = str(ei.value)
    assert "\n" not in msg and "does not fit" in msg and "task.fit=shrink" in msg


def test_shrinks_into_the_box_when_asked():
    task = _Task(PathConfig(fit="shrink", margin=0.1))
    task.reset(X0, _reach((0.0, 0.0), (0.004, 0.02)))
    k = task.placement["scale"]
    assert 0 < k < 1
    drawn = [p for p in task.trajectory.pieces if p.draw]
    t = np.linspace(drawn[0].t0, drawn[-1].t1, 3000)
    xs, _ = task.trajectory.sample(t)
    assert xs[:, 0].min() >= 0.0004 - 1e-7 and xs[:, 0].max() <= 0.0036 + 1e-7
    assert (xs[:, 0].max() - xs[:, 0].min()) == pytest.approx(0.0032, rel=1e-3)


def test_no_or_broken_reach_anchors_at_the_tip():
    for reach in (None, np.full((2, 3), np.nan)):
        task = _Task(PathConfig())
        task.reset(X0, reach)
        drawn = task.trajectory.pieces[0]
        assert drawn.draw and drawn.t0 == pytest.approx(0.0, abs=1e-6)


def test_place_tip_ignores_the_box():
    strokes, _rec = place(Drawing([_strokes()]), X0, _reach((0, 0), (0.001, 0.001)), where="tip")
    np.testing.assert_allclose(strokes[0].start(), X0[:2])


@pytest.mark.parametrize("cls", [FlowerTask, HeartTask, StarTask])
def test_shapes_are_closed_sized_and_constant_speed(cls):
    task = cls(cls.Config(size=0.008))
    task.reset(X0)
    tr = task.trajectory
    t, x, v = _dense(tr, 2e-3)
    np.testing.assert_allclose(x[0], x[-1], atol=1e-6)  # closed
    ext = (x[:, :2].max(0) - x[:, :2].min(0)).max()
    assert ext == pytest.approx(0.008, rel=1e-3)
    sp = np.linalg.norm(v, axis=1)
    cruise = np.zeros(len(t), bool)
    for a, b in tr.cruise:
        cruise |= (t >= a) & (t <= b)
    assert cruise.mean() > 0.5 and np.allclose(sp[cruise], V)
    assert np.linalg.norm(np.diff(v, axis=0), axis=1).max() < 0.02 * V


def test_shapes_are_registered():
    pm = jacctl.PluginManager()
    for name in ("flower", "heart", "star", "letters", "svg", "circle"):
        assert pm.get("task", name).kind == "task"
