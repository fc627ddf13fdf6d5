"""Letters: single-stroke glyphs, layouts, and the per-letter summary."""

import itertools

import numpy as np
import pytest
from jacctl_tasks.letters import ALPHABET, GLYPHS, LettersTask, glyph_cubics, glyph_stroke

import jacctl

CAPS = {"font": "capitals", "corner": 15.0}  # the 26 Bezier capitals, as before Hershey

X0 = np.array([0.0, 0.0, 0.02])


def test_every_letter_has_a_glyph():
    assert sorted(GLYPHS) == list(ALPHABET)
    shapes = {tuple(np.round(np.vstack(glyph_cubics(g)).ravel(), 3)) for g in GLYPHS.values()}
    assert len(shapes) == 26  # all different


@pytest.mark.parametrize("letter", list(ALPHABET))
def test_glyph_is_one_stroke_inside_its_box(letter):
    cubics = glyph_cubics(GLYPHS[letter])
    assert cubics
    for a, b in itertools.pairwise(cubics):
        np.testing.assert_allclose(a[-1], b[0], atol=1e-9)  # continuous: one stroke
    pts = glyph_stroke(letter, 1.0).sample(200)
    tol = 1e-4  # the cubic arcs of round letters bulge by up to 3e-4 of their radius
    assert pts[:, 0].min() >= -tol and pts[:, 0].max() <= 0.85
    lo = -0.12 if letter == "Q" else -tol  # only Q's tail dips below the baseline
    assert pts[:, 1].min() >= lo and pts[:, 1].max() <= 1.0 + tol
    assert pts[:, 1].max() >= 1.0 - tol and pts[:, 1].min() <= tol  # full cap height
    # smooth inside each cubic: no zero-length pieces
    for c in cubics:
        assert np.linalg.norm(c[3] - c[0]) > 1e-3 or np.linalg.norm(c[1] - c[0]) > 1e-3


def test_text_is_written_letter_by_letter_at_the_speed():
    task = LettersTask(LettersTask.Config(**CAPS, text="hi ab", height=0.005, speed=0.0008))
    task.reset(X0)
    drawn = [p for p in task.trajectory.pieces if p.draw]
    assert [p.label for p in drawn] == ["0:H", "1:I", "3:A", "4:B"]
    t = np.arange(0, task.duration, 0.01)
    x, v = task.trajectory.sample(t)
    assert np.linalg.norm(v, axis=1).max() <= 0.0008 * (1 + 1e-9)
    assert (x[:, 1].max() - x[:, 1].min()) == pytest.approx(0.005, rel=1e-3)
    # on a line: the letters follow each other left to right, the space leaves a gap
    xs = [task.trajectory.sample(np.linspace(p.t0, p.t1, 50))[0][:, 0] for p in drawn]
    assert xs[0].max() < xs[1].min() and xs[2].min() - xs[1].max() > 0.005 * 0.9


def test_default_is_the_alphabet_at_about_a_millimetre_per_second():
    task = LettersTask(LettersTask.Config(**CAPS))
    assert task.config.text == ALPHABET and task.config.speed == pytest.approx(0.001)
    assert len([p for p in task.trajectory.pieces if p.draw]) == 26


def test_unknown_characters_fail_with_one_line():
    with pytest.raises(jacctl.JacctlError) as ei:
        LettersTask(LettersTask.Config(**CAPS, text="ab3!"))
    assert "\n" not in str(ei.value) and "'!3'" in str(ei.value)
    with pytest.raises(jacctl.JacctlError):
        LettersTask(LettersTask.Config(**CAPS, text="   "))


def test_auto_layout_writes_in_place_when_the_line_does_not_fit():
    reach = np.array([[-0.005, -0.005, 0.0], [0.005, 0.005, 0.04]])
    task = LettersTask(LettersTask.Config(**CAPS, text="ABC", height=0.005))
    task.reset(X0, reach)
    assert not task._drawing.together
    for p in [p for p in task.trajectory.pieces if p.draw]:
        x, _ = task.trajectory.sample(np.linspace(p.t0, p.t1, 400))
        mid = (x[:, :2].min(0) + x[:, :2].max(0)) / 2
        np.testing.assert_allclose(mid, (0, 0), atol=2e-5)  # each centred in the box
    wide = np.array([[-0.05, -0.01, 0.0], [0.05, 0.01, 0.04]])
    task.reset(X0, wide)
    assert task._drawing.together  # the line fits: written side by side
    with pytest.raises(jacctl.JacctlError, match="each letter"):
        LettersTask(LettersTask.Config(**CAPS, text="ABC", height=0.02, fit="refuse")).reset(
            X0, reach)


def _synthetic(task, offsets, travel_err=0.01, stop_at=None):
    tr = task.trajectory
    t = np.arange(0, tr.duration if stop_at is None else stop_at, 0.02)
    x_ref, _ = tr.sample(t)
    x = x_ref.copy()
    x[~tr.drawing_mask(t), 0] += travel_err  # a large error while travelling: not counted
    for p in tr.pieces:
        if p.draw:
            i = int(p.label.split(":")[0])
            m = (t >= p.t0) & (t <= p.t1)
            x[m, 1] += offsets[i]
    return t, x_ref, x


def test_per_letter_summary_counts_each_letter_only():
    task = LettersTask(LettersTask.Config(**CAPS, text="AB", height=0.005))
    task.reset(X0)
    t, x_ref, x = _synthetic(task, {0: 0.0002, 1: 0.0015})
    out = task.summary(t, x_ref, x)["letters"]
    assert [e["letter"] for e in out] == ["A", "B"]
    assert out[0]["mean_xy_mm"] == pytest.approx(0.2, abs=1e-6)
    assert out[0]["p95_xy_mm"] == pytest.approx(0.2, abs=1e-6)
    assert out[0]["status"] == "completed"
    assert out[1]["mean_xy_mm"] == pytest.approx(1.5, abs=1e-6)
    assert out[1]["status"] == "degraded"  # above degraded_mm = 1 mm
    assert set(out[0]) >= {"letter", "mean_xy_mm", "p95_xy_mm", "status"}


def test_per_letter_summary_of_a_run_that_stopped_early():
    task = LettersTask(LettersTask.Config(**CAPS, text="ABC", height=0.005))
    task.reset(X0)
    b = next(p for p in task.trajectory.pieces if p.label == "1:B")
    t, x_ref, x = _synthetic(task, {0: 0.0, 1: 0.0, 2: 0.0}, stop_at=(b.t0 + b.t1) / 2)
    out = task.summary(t, x_ref, x)["letters"]
    assert [e["status"] for e in out] == ["completed", "incomplete", "not written"]
    assert out[2]["mean_xy_mm"] is None
    assert task.summary(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)))["letters"][0][
        "status"] == "not written"


def test_letters_through_the_plugin_manager():
    pm = jacctl.PluginManager()
    task = pm.build("task", "letters", {"text": "xyz"}) if hasattr(pm, "build") else None
    if task is None:
        plugin = pm.get("task", "letters")
        task = plugin.factory(plugin.factory.Config(text="xyz"))
    labels = [p.label for p in task.trajectory.pieces if p.draw]  # Hershey futural: x, y
    assert sorted(set(labels), key=labels.index) == ["0:x", "1:y", "2:z"]  # 2 strokes each


def test_repeat_writes_the_text_several_times_in_one_run():
    import numpy as np

    from jacctl_tasks.letters import LettersTask

    reach = np.array([[-0.01, -0.01, -0.01], [0.01, 0.01, 0.01]])
    once, thrice = (LettersTask(LettersTask.Config(**CAPS, text="ab", repeat=k)) for k in (1, 3))
    for t in (once, thrice):
        t.reset(np.zeros(3), reach)
    assert [ch for _, ch in thrice.letters] == ["A", "B"] * 3
    assert thrice.duration > 2.5 * once.duration


def test_letters_and_tracking_time_are_bounded():
    from jacctl_tasks.letters import MAX_LETTERS

    with pytest.raises(jacctl.JacctlError, match=f"at most {MAX_LETTERS} are allowed"):
        LettersTask(LettersTask.Config(**CAPS, text="AB", repeat=MAX_LETTERS // 2 + 1))
    with pytest.raises(jacctl.JacctlError, match="at most 28800 s of tracking"):
        LettersTask(LettersTask.Config(**CAPS, text="I" * 50, height=0.1, speed=1e-5))
