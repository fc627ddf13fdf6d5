"""SVG drawings: every path command, transforms, units, subpaths, and broken files."""

import numpy as np
import pytest
from jacctl_tasks.paths import Cubic, Line
from jacctl_tasks.svg import PX, SvgTask, load_strokes

import jacctl

NS = 'xmlns="http://www.w3.org/2000/svg"'


def _svg(tmp_path, body, root="", name="d.svg"):
    f = tmp_path / name
    f.write_text(f"<svg {NS} {root}>{body}</svg>")
    return f


def _pts(stroke, n=200):
    return stroke.sample(n)


def _one(tmp_path, d, **kw):
    (s,) = load_strokes(_svg(tmp_path, f'<path d="{d}"/>'), **kw)
    return s


def test_lines_h_v_absolute_and_relative(tmp_path):
    for d in ("M 1 2 H 11 V 12 H 1 Z", "m 1 2 h 10 v 10 h -10 z", "M1,2 L11,2 11,12 l-10,0 Z"):
        s = _one(tmp_path, d)
        assert all(isinstance(g, Line) for g in s.segments) and len(s.segments) == 4
        corners = np.array([g.p0 for g in s.segments])
        np.testing.assert_allclose(corners, [[1, -2], [11, -2], [11, -12], [1, -12]])  # y up
        np.testing.assert_allclose(s.end(), s.start())  # Z closes


def test_cubic_and_smooth_cubic_reflect_the_control_point(tmp_path):
    for d in ("M 0 0 C 0 10 10 10 10 0 S 20 -10 20 0", "m 0 0 c 0 10 10 10 10 0 s 10 -10 10 0"):
        s = _one(tmp_path, d)
        assert all(isinstance(g, Cubic) for g in s.segments)
        np.testing.assert_allclose(s.segments[1].p, [[10, 0], [10, 10], [20, 10], [20, 0]],
                                   atol=1e-9)  # (10, -10) reflected, then y flipped


def test_quadratic_and_smooth_quadratic(tmp_path):
    for d in ("M 0 0 Q 5 10 10 0 T 20 0", "m 0 0 q 5 10 10 0 t 10 0"):
        s = _one(tmp_path, d)
        # the T control point is the reflection (15, -10); check the curve's midpoint
        mid = s.segments[1].point(np.array([0.5]))[0]
        np.testing.assert_allclose(mid, [15, 5], atol=1e-9)  # 0.25 a + 0.5 c + 0.25 b, y up
        mid0 = s.segments[0].point(np.array([0.5]))[0]
        np.testing.assert_allclose(mid0, [5, -5], atol=1e-9)


@pytest.mark.parametrize("d,centre,r", [
    ("M 10 0 A 10 10 0 0 1 -10 0", (0, 0), 10),           # absolute half circle
    ("M 10 0 a 10 10 0 0 0 -20 0", (0, 0), 10),           # relative, other sweep
    ("M 0 0 a 5 5 0 1 1 5 5", None, 5),                  # large-arc flag
])
def test_arcs_lie_on_their_circle(tmp_path, d, centre, r):
    s = _one(tmp_path, d)
    pts = _pts(s, 400)
    if centre is None:
        c = s.segments[0].c
    else:
        c = np.array(centre)
    np.testing.assert_allclose(np.linalg.norm(pts - c, axis=1), r, rtol=1e-9)


def test_large_arc_flag_takes_the_long_way(tmp_path):
    short = _one(tmp_path, "M 0 0 A 5 5 0 0 1 5 5").segments[0].length()
    long = _one(tmp_path, "M 0 0 A 5 5 0 1 1 5 5").segments[0].length()
    assert short == pytest.approx(np.pi * 5 / 2, rel=1e-5)
    assert long == pytest.approx(3 * np.pi * 5 / 2, rel=1e-5)


def test_rotated_elliptic_arc(tmp_path):
    s = _one(tmp_path, "M 0 0 A 8 3 30 0 1 10 4")
    g = s.segments[0]
    np.testing.assert_allclose(g.point(np.array([0.0, 1.0])), [[0, 0], [10, -4]], atol=1e-9)
    # points satisfy the ellipse equation in its own frame
    pts = g.point(np.linspace(0, 1, 50)) - g.c
    th = np.radians(-30)  # rotation as seen with y up
    R = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])
    q = pts @ R.T
    np.testing.assert_allclose((q[:, 0] / 8) ** 2 + (q[:, 1] / 3) ** 2, 1, rtol=1e-9)


def test_nested_group_transforms(tmp_path):
    f = _svg(tmp_path, '<g transform="translate(100,0)"><g transform="scale(2)">'
                       '<path transform="rotate(90)" d="M 0 0 L 10 0"/></g></g>')
    (s,) = load_strokes(f)
    np.testing.assert_allclose([s.start(), s.end()], [[100, 0], [100, -20]], atol=1e-9)
    f = _svg(tmp_path, '<g transform="matrix(1 0 0 1 5 5)"><g transform="rotate(45)">'
                       '<circle cx="0" cy="0" r="3"/></g></g>', name="c.svg")
    (s,) = load_strokes(f)
    np.testing.assert_allclose(np.linalg.norm(_pts(s) - (5, -5), axis=1), 3, rtol=1e-9)


def test_units_and_viewbox(tmp_path):
    f = _svg(tmp_path, '<path d="M 0 5 L 20 5"/>', 'width="40mm" height="20mm" viewBox="0 0 20 10"')
    task = SvgTask(SvgTask.Config(file=str(f), size=0.0))
    (s,) = task._drawing.strokes
    assert s.segments[0].length() == pytest.approx(0.040, rel=1e-6)  # 20 units = 40 mm
    (s,) = load_strokes(_svg(tmp_path, '<path d="M 0 0 L 96 0"/>', name="px.svg"))
    assert s.segments[0].length() * PX == pytest.approx(0.0254)  # 96 px = one inch


def test_subpaths_become_strokes_joined_by_travel(tmp_path):
    f = _svg(tmp_path, '<path id="two" d="M 0 0 L 10 0 M 0 5 l 10 0 Z"/>'
                       '<rect id="box" x="0" y="20" width="5" height="5"/>')
    strokes = load_strokes(f)
    assert [s.label for s in strokes] == ["two#0", "two#1", "box#0"]
    task = SvgTask(SvgTask.Config(file=str(f), size=0.01, path_id="two"))
    task.reset(np.array([0.0, 0.0, 0.1]))
    kinds = [p.draw for p in task.trajectory.pieces]
    assert kinds == [True, False, True]
    t = np.arange(0, task.duration, 0.01)
    x, _v = task.trajectory.sample(t)
    assert np.linalg.norm(np.diff(x, axis=0), axis=1).max() <= 0.001 * 0.01 * (1 + 1e-6)
    ext = x[:, :2].max(0) - x[:, :2].min(0)
    assert ext.max() == pytest.approx(0.01, rel=1e-6)


def test_path_id_picks_one_shape(tmp_path):
    f = _svg(tmp_path, '<path id="a" d="M 0 0 L 1 0"/><path id="b" d="M 0 0 L 0 7"/>')
    (s,) = load_strokes(f, "b")
    assert s.segments[0].length() == pytest.approx(7)
    with pytest.raises(jacctl.JacctlError, match="no shape with id 'c'.*a, b"):
        load_strokes(f, "c")


@pytest.mark.parametrize("content", [
    "",                                                    # empty file
    "this is not xml",                                     # not XML
    f"<svg {NS}><path d='M 0 0 L 1 1'",                    # truncated XML
    f"<svg {NS}></svg>",                                   # no shapes
    f"<svg {NS}><g><text>hi</text></g></svg>",             # no paths
    f"<svg {NS}><path d='M 0 0'/></svg>",                  # nothing with length
    f"<svg {NS}><path d='M 0 0 L foo'/></svg>",            # malformed numbers
    f"<svg {NS}><path d='M 0 0 X 1 1'/></svg>",            # unknown command
    f"<svg {NS}><path d='M 0 0 A 5 5 0 0 1 10'/></svg>",   # too few arc arguments
    "<html><body>no svg</body></html>",                    # other XML
])
def test_broken_files_fail_with_one_line(tmp_path, content):
    f = tmp_path / "bad.svg"
    f.write_text(content)
    with pytest.raises(jacctl.JacctlError) as ei:
        SvgTask(SvgTask.Config(file=str(f)))
    assert "\n" not in str(ei.value) and str(ei.value)


def test_missing_file_and_no_file(tmp_path):
    for name in (str(tmp_path / "nope.svg"), ""):
        with pytest.raises(jacctl.JacctlError) as ei:
            SvgTask(SvgTask.Config(file=name))
        assert "\n" not in str(ei.value)


def test_a_drawing_that_cannot_fit_is_refused(tmp_path):
    f = _svg(tmp_path, '<circle cx="0" cy="0" r="5"/>')
    task = SvgTask(SvgTask.Config(file=str(f), size=0.02, fit="refuse"))
    reach = np.array([[0, 0, 0], [0.01, 0.01, 0.01]])
    with pytest.raises(jacctl.JacctlError, match="does not fit") as ei:
        task.reset(np.array([0.005, 0.005, 0.005]), reach)
    assert "\n" not in str(ei.value)
    shrink = SvgTask(SvgTask.Config(file=str(f), size=0.02, fit="shrink"))
    shrink.reset(np.array([0.005, 0.005, 0.005]), reach)
    assert shrink.placement["scale"] == pytest.approx(0.5)  # 10 mm box, no margin


@pytest.mark.parametrize("transform", [
    "skewX(30)", "scale(1,-1)", "scale(-1,1) rotate(20)", "matrix(1 0.3 -0.4 1.2 3 4)",
])
def test_arcs_stay_exact_under_skew_and_reflection(tmp_path, transform):
    f = _svg(tmp_path, f'<g transform="{transform}"><g transform="translate(2,-1)">'
                       '<path d="M 11 2 A 10 10 0 0 1 1 12"/></g></g>')
    (s,) = load_strokes(f)
    import svgelements as se

    inv = ~se.Matrix(f"{transform} translate(2,-1)")  # SVG order: the inner group first
    pts = s.sample(100) * (1, -1)  # back to SVG's y-down
    back = np.array([inv.point_in_matrix_space(tuple(p)) for p in pts])
    back = np.array([[p[0], p[1]] for p in back])
    np.testing.assert_allclose(np.linalg.norm(back - (1, 2), axis=1), 10, rtol=1e-9)
    ang = np.degrees(np.arctan2(back[:, 1] - 2, back[:, 0] - 1))
    assert ang.min() > -1e-6 and ang.max() < 90 + 1e-6  # the quarter from 0 to 90 degrees
    mid = np.degrees(np.arctan2(*(back[len(back) // 2] - (1, 2))[::-1]))
    assert 30 < mid < 60


@pytest.mark.slow
def test_work_a_drawing_asks_for_is_bounded(tmp_path):
    from jacctl_tasks.paths import MAX_SEGMENTS

    many = tmp_path / "many.svg"
    d = "M 0 0 " + " ".join(f"L {i % 7} {i % 5}" for i in range(MAX_SEGMENTS + 1))
    many.write_text(f'<svg xmlns="http://www.w3.org/2000/svg"><path d="{d}"/></svg>')
    with pytest.raises(jacctl.JacctlError, match=f"more than {MAX_SEGMENTS} segments"):
        SvgTask(SvgTask.Config(file=str(many)))
    huge = tmp_path / "huge.svg"  # 1e9 px at its physical size: 264 km of path
    huge.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="1000000000" '
                    'height="10"><path d="M 0 0 L 1000000000 0"/></svg>')
    with pytest.raises(jacctl.JacctlError, match="the path is .* m long: at most 30 m"):
        SvgTask(SvgTask.Config(file=str(huge), size=0))
    big = tmp_path / "big.svg"
    big.write_bytes(b" " * 5_000_001)
    with pytest.raises(jacctl.JacctlError, match="at most 5 MB"):
        SvgTask(SvgTask.Config(file=str(big)))
