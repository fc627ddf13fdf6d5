"""Words: Hershey text, pen lifts between strokes, the arm placing letters, page.png."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import jacctl
from jacctl import ArmInfo
from jacctl.arm import ArmStage
from jacctl.page import ink_polylines, render
from jacctl_tasks.letters import LettersTask
from jacctl_tasks.hershey import origins
from jacctl_tasks.paths import bbox

ARM = ArmInfo(moves=True, lift=0.006, speed=0.01, settle_s=0.3, reach=0.06)
X0 = np.array([0.01, -0.02, 0.05])
REACH = np.array([[0.008, -0.0225, 0.04], [0.012, -0.0175, 0.06]])  # 4 x 5 mm


def _task(text, arm=ARM, **kw):
    task = LettersTask(LettersTask.Config(text=text, **kw))
    task.use_arm(arm)
    task.reset(X0, REACH)
    return task


def test_hershey_text_has_lowercase_digits_punctuation_and_multi_stroke_glyphs():
    task = _task("it 4!", height=0.0035)  # every glyph whole in the 3.2 x 4 mm room
    labels = [p.label for p in task.trajectory.pieces if p.draw]
    assert labels.count("0:i") == 2 and labels.count("1:t") == 2  # the dot, the bar
    assert labels.count("3:4") == 2 and labels.count("4:!") == 2
    assert [ch for _, ch in task.letters] == ["i", "t", "4", "!"]


def test_every_letter_is_written_at_its_size_inside_the_reach_and_the_sheet():
    task = _task("ab\ncd", height=0.004)
    lo_r, hi_r = REACH[0, :2], REACH[1, :2]
    sheet = np.array(task.config.sheet)
    for p in task.trajectory.pieces:
        if not p.draw:
            continue
        t = np.linspace(p.t0, p.t1, 200)
        x, _ = task.trajectory.sample(t)
        o = np.array([task.arm_offset(ti) for ti in t])
        fingers = x[:, :2] - o[:, :2]
        assert np.all(fingers >= lo_r - 1e-6) and np.all(fingers <= hi_r + 1e-6)
        assert np.all(np.abs(x[:, :2] - X0[:2]) <= sheet / 2 + 1e-9)
        assert np.allclose(o[:, 2], 0.0)  # pen down: the arm is not lifting
    assert task.placement["scale"] == 1.0  # the size asked for, not shrunk
    assert task.placement["letter_mm"][1] == pytest.approx(4.0, abs=0.05)  # cap height
    # the second line is below the first
    first = [p for p in task.trajectory.pieces if p.draw and p.label == "0:a"][0]
    third = [p for p in task.trajectory.pieces if p.draw and p.label == "3:c"][0]
    assert task.reference(third.t0)[0][1] < task.reference(first.t0)[0][1] - 0.004


def _sheet_points(task):
    """Points of the drawn reference on the sheet (m, xy), every 20 um of time at 1 mm/s."""
    tr = task.trajectory
    out = [tr.sample(np.arange(p.t0, p.t1, 0.02))[0][:, :2] for p in tr.pieces if p.draw]
    return np.vstack(out)


def test_a_letter_larger_than_the_reach_is_written_at_its_size_in_parts():
    """orca-sim's fingers reach 2 x 6 mm: a 5 mm "hello" keeps its size, each letter the
    arm cannot place whole is written in parts inside the reach, the parts meet on the
    sheet, and a letter a little taller than the room is cut in halves, not a sliver."""
    reach = np.array([[0.009, -0.0231, 0.04], [0.011, -0.0169, 0.06]])  # 2 x 6.2 mm
    task = LettersTask(LettersTask.Config(text="hello", height=0.005))
    task.use_arm(ARM)
    task.reset(X0, reach)
    whole = LettersTask(LettersTask.Config(text="hello", height=0.005))
    whole.use_arm(ARM)
    whole.reset(X0, np.array([[0.0, -0.03, 0.04], [0.02, -0.01, 0.06]]))  # 20 mm: no parts
    assert whole.placement["placements"] == 5
    rec = task.placement
    assert rec["scale"] == 1.0 and rec["letter_mm"][1] == pytest.approx(5.0, abs=0.05)
    assert rec["letters_in_parts"] == 5 and rec["placements"] > 5
    room = np.array(rec["part_mm"]) / 1e3
    lo_r, hi_r = reach[0, :2], reach[1, :2]
    ells = []
    for p in task.trajectory.pieces:
        if not p.draw:
            continue
        t = np.linspace(p.t0, p.t1, 200)
        x, _ = task.trajectory.sample(t)
        fingers = x[:, :2] - np.array([task.arm_offset(ti) for ti in t])[:, :2]
        assert np.all(fingers >= lo_r - 1e-6) and np.all(fingers <= hi_r + 1e-6)
        assert np.all(np.ptp(fingers, axis=0) <= room + 1e-6)
        if p.label == "2:l":
            ells.append(np.ptp(x[:, 1]))
    # the "l" (5 mm, 0.04 mm taller than the room) in two near halves
    assert len(ells) == 2 and min(ells) > 0.4 * 0.005
    # the same ink on the sheet as the letters written whole, within 20 um both ways
    a, b = _sheet_points(task), _sheet_points(whole)
    assert cKDTree(b).query(a)[0].max() < 2e-5 and cKDTree(a).query(b)[0].max() < 2e-5


def test_no_height_asked_is_the_largest_that_fits_the_reach_and_one_asked_is_kept():
    reach = np.array([[0.009, -0.0231, 0.04], [0.011, -0.0169, 0.06]])  # 2 x 6.2 mm
    auto = LettersTask(LettersTask.Config(text="hello"))
    auto.use_arm(ARM)
    auto.reset(X0, reach)
    rec = auto.placement
    room = np.array(rec["part_mm"])
    assert rec["placements"] == 5 and rec["letters_in_parts"] == 0  # each letter whole
    assert 0.4 < rec["scale"] < 0.7 and np.all(np.array(rec["letter_mm"]) <= room + 1e-3)
    assert np.isclose(rec["letter_mm"], room, rtol=2e-3).any()  # as large as fits
    assert rec["height_mm"] == pytest.approx(5.0 * rec["scale"], abs=1e-3)
    asked = LettersTask(LettersTask.Config(text="hello", height=0.005))
    asked.use_arm(ARM)
    asked.reset(X0, reach)
    assert asked.placement["scale"] == 1.0 and asked.placement["letters_in_parts"] == 5
    no_arm = LettersTask(LettersTask.Config(text="hello"))  # without an arm: 5 mm as before
    lo, hi = bbox(no_arm.drawing(together=False).groups[0])
    assert hi[1] - lo[1] == pytest.approx(0.005, abs=1e-5)


def test_the_pen_is_lifted_through_every_travel():
    task = _task("il", height=0.004)
    tr = task.trajectory
    for p in tr.pieces:
        if p.draw or p.t1 - p.t0 < 1.0:
            continue
        t = np.linspace(p.t0, p.t1 - 1e-6, 400)
        o = np.array([task.arm_offset(ti) for ti in t])
        down = np.array([task.pen_down(ti) for ti in t])
        assert not down.any()
        # whenever the fingers' reference moves in the plane, the base is lifted fully
        x, _ = tr.sample(t)
        moving = np.r_[False, np.linalg.norm(np.diff(x[:, :2] - o[:, :2], axis=0), axis=1)
                       > 1e-9]
        assert np.all(o[moving, 2] >= 0.99 * ARM.lift)
    plan = task.arm_plan()
    assert plan and all(d > 0 for _, d, _ in plan)
    assert [t0 for t0, _, _ in plan] == sorted(t0 for t0, _, _ in plan)


def test_a_line_wider_than_the_sheet_wraps_at_a_space_or_else_between_letters():
    """With an arm that moves the text is laid out on the sheet at its size: a line that
    would pass the sheet's width breaks before the word that does not fit (a word wider
    than the sheet between its letters), so the 26 capitals at 5 mm (121 mm in one line)
    fit a 100 mm sheet in two lines."""
    task = _task("ABCDEFGHIJKLMNOPQRSTUVWXYZ", height=0.005)
    lo, hi = bbox(task.drawing(together=True).strokes)
    assert hi[0] - lo[0] <= 0.1 and 0.005 * 2 < hi[1] - lo[1] < 0.005 * 3
    at = origins("the lazy dog", lambda ch: 1.0, 2.0, width=5.0)  # unit-wide characters
    assert [at[k] for k in (0, 4, 9)] == [(0.0, 0.0), (0.0, -2.0), (0.0, -4.0)]  # t, l, d
    at = origins("abcdefg", lambda ch: 1.0, 2.0, width=5.0)  # a word wider than the line
    assert [y for _, y in at] == [0.0] * 5 + [-2.0] * 2
    no_arm = LettersTask(LettersTask.Config(text="ABCDEFGHIJKLMNOPQRSTUVWXYZ"))
    lo, hi = bbox(no_arm.drawing(together=True).strokes)  # without an arm: one line
    assert hi[0] - lo[0] > 0.1


def test_a_text_that_does_not_fit_the_sheet_is_refused_in_one_line():
    with pytest.raises(jacctl.JacctlError) as ei:  # four lines of 8 mm on a 2 cm sheet
        _task("a long line of words", height=0.008, sheet=(0.05, 0.02))
    assert "\n" not in str(ei.value) and "sheet" in str(ei.value)
    with pytest.raises(jacctl.JacctlError) as ei:  # a letter beyond the fingers' reach
        _task("ab", height=0.02, fit="refuse")
    assert "\n" not in str(ei.value) and "reach" in str(ei.value)


def test_ink_breaks_where_the_paper_reported_no_contact():
    t = np.arange(10) * 0.02
    xy = np.column_stack([np.linspace(0, 0.002, 10), np.zeros(10)])
    contact = np.array([1, 1, 1, 0, 0, 0, 1, 1, 1, 1])
    lines = ink_polylines(t, xy, contact)
    assert [len(p) for p in lines] == [3, 4]
    img = render(lines, (0.001, 0.0), sheet=(0.004, 0.002), px_per_mm=20, line_mm=0.3)
    assert img.shape == (40, 80)
    row = img[20]  # ink to x = 0.44 mm (px 29) and from 1.33 mm (px 47), 6 px wide
    assert (row[35:41] == 255).all() and (row[22:28] < 128).all() and (row[50:58] < 128).all()


class _FakeArm(jacctl.Arm):
    info = ARM

    def __init__(self):
        self.o, self.calls = np.zeros(3), []

    def move(self, offset, duration):
        self.calls.append((offset.copy(), duration))
        self.o = np.asarray(offset, float)

    def where(self):
        return self.o


def test_the_stage_starts_the_planned_moves_and_is_busy_through_them():
    task = _task("il", height=0.004)
    arm = _FakeArm()
    stage = ArmStage(arm, window_s=1.0)
    stage.start(task)
    J = np.ones((2, 3))
    for ts in np.arange(0.0, task.duration, 0.02):
        stage.act(ts, J)
        if task.pen_down(ts) and not any(t0 <= ts <= t0 + d + ARM.settle_s
                                         for t0, d, _ in task.arm_plan()):
            assert not stage.busy(ts)
    assert len(arm.calls) == len(task.arm_plan())
    assert stage.busy(task.arm_plan()[0][0] + 0.01)
    s = stage.summary()["arm"]
    assert s["transitions"] and all(m["dJ_move"] == 0.0 for m in s["transitions"]
                                    if "dJ_move" in m)


@pytest.mark.slow
def test_shadow_writes_no_on_paper_the_travel_leaves_no_ink_and_j_survives_the_move(tmp_path):
    res = jacctl.run(hand="shadow", task="letters", seed=1, out=tmp_path / "r", figures=False,
                     set={"task": {"text": "no", "height": 0.004},
                          "hand": {"surface": "paper", "axes": "xy"}})
    s = res.summary
    assert s["status"] == "completed", s["reason"]
    letters = s["letters"]
    assert all(e["mean_xy_mm"] <= 0.3 for e in letters)
    # the first letter after the move (o) is as good as the one before it (n), within noise
    assert letters[1]["mean_xy_mm"] <= 2 * letters[0]["mean_xy_mm"] + 0.05
    run = jacctl.load_run(tmp_path / "r", ["t", "phase", "contact", "pen", "arm_z",
                                           "x_true_z"], phase=2)
    st = run.steps
    lifted = st["arm_z"] > 0.99 * 0.006  # fully up (arm.lift): the first lift
    down = st["pen"] > 0.5  # writing
    # each stroke starts with the tip arm.press (0.75 mm) into the sheet, whose top is where
    # the tip was at tracking start: the arm lowers until the pen touches, then presses
    from jacctl_hands.mujoco.arm import SimArm
    starts = np.flatnonzero(np.diff(down.astype(int)) == 1) + 1
    depth = st["x_true_z"][0] - st["x_true_z"][starts]
    press = SimArm.Config().press
    assert len(starts) >= 3 and np.all(np.abs(depth - press) < 3e-4), depth
    assert lifted.any() and not (st["contact"][lifted] > 0.5).any()  # up: no ink
    # the sheet comes up under the lifted pen: no touch before the first lowering (it
    # marked the page where the excitation had left the tip)
    assert not (st["contact"][: int(np.argmax(lifted))] > 0.5).any()
    # the sheet is the run's output: written without the figures too
    assert (tmp_path / "r" / "page.png").is_file() and not (tmp_path / "r" / "path.png").exists()


def test_xyz_grasp_poses_are_remade_for_a_run_in_xy():
    """Wuji's grasp was made for xyz: its height eats the poses' joint budget (max_dq), so
    in the plane the four axis poses reach 0.6-1.25 mm and the diagonals 3 mm, a band. For a
    run in xy (paper) the poses are made for xy: every one carries the tip the search's
    amplitude (3 mm along its in-plane direction) within max_dq; an xy grasp is kept."""
    from jacctl_hands.grasping.description import search_params
    from jacctl_hands.grasping.poses import poses_for_axes
    from jacctl_hands.mujoco import Grasp
    from jacctl_hands.orca_sim import OrcaSimHand
    from jacctl_hands.wuji import DATA, WujiHand

    g = Grasp.load(DATA)
    sp = search_params(WujiHand.DESCRIPTION["search"])
    J = g.jacobian[:2]
    before = np.linalg.norm((g.grip_poses - g.q0) @ J.T, axis=1)
    assert g.axes == "xyz" and before[:4].max() < 0.0015  # the band
    xy = poses_for_axes(g, "xy", sp["amplitude"], sp["max_dq"])
    moved = (xy.grip_poses - g.q0) @ J.T
    assert xy.axes == "xy" and np.allclose(np.linalg.norm(moved, axis=1), 0.003 * np.array(
        [1, 1, 1, 1, np.sqrt(2), np.sqrt(2)]) / np.sqrt(2), rtol=1e-6)
    assert np.abs(xy.grip_poses - g.q0).max() <= sp["max_dq"] + 1e-12
    assert poses_for_axes(g, "xyz", sp["amplitude"], sp["max_dq"]) is g
    orca = Grasp.load(OrcaSimHand.DESCRIPTION["grasp"])
    assert orca.axes == "xy" and poses_for_axes(orca, "xy", 0.003, 0.05) is orca


@pytest.mark.slow
def test_wuji_writes_text_on_paper(tmp_path):
    """With its xyz grasp's poses the excitation swept a band, J's other in-plane direction
    came out of it 60 times too weak, and every text on paper diverged (9 of 9, seeds
    2421-2808); with poses made for xy it completes (this text too diverges without them:
    checked). And the ink stays on the letters: when a mesh fingertip met the pen at one or
    two contact points, flipping as the finger rolled (``hand.multiccd=true``, MuJoCo 4's
    default), the pen turned at each flip, strokes began with a scribble and this text's
    ink went 0.82 mm off its letters; with one point per pair (the runs' default) 0.22 mm."""
    res = jacctl.run(hand="wuji", task="letters", seed=2814, out=tmp_path / "r", figures=False,
                     set={"task": {"text": "lux"}, "hand": {"surface": "paper"}})
    s = res.summary
    assert s["status"] == "completed", s["reason"]
    assert [e["status"] for e in s["letters"]] == ["completed"] * 3
    assert all(e["mean_xy_mm"] <= 0.3 for e in s["letters"]), s["letters"]
    st = np.genfromtxt(tmp_path / "r" / "steps.csv", delimiter=",", names=True)
    ink = (st["contact"] > 0.5) & (st["phase"] == 2)
    off = 1e3 * np.hypot(st["x_true_x"] - st["x_ref_x"], st["x_true_y"] - st["x_ref_y"])[ink]
    assert ink.sum() > 500 and off.max() <= 0.4, off.max()


@pytest.mark.slow
def test_the_arm_holds_the_tip_pressed_into_the_sheet_while_the_fingers_move_it():
    """In xy on paper the fingers do not control the height, and a finger's motion lifts
    the tip off the sheet or pushes it in. The sim arm's height servo (``arm.follow_s``)
    keeps the tip ``press`` into the sheet through it; set down once and held (0), the tip
    goes where the fingers take it. Real MuJoCo: Wuji, its grip, the mount's slide joints."""
    from jacctl_hands.mujoco.arm import SimArm

    p = jacctl.plan({"hand": "wuji"}, sets={"hand": {"surface": "paper"}})
    pm = jacctl.PluginManager()

    def tip_after(follow, joint, dq):
        hand = pm.get("hand", "wuji").factory(p.configs["hand"])
        arm = SimArm(SimArm.Config(follow_s=follow))
        arm.attach(hand)
        info = hand.open(np.random.default_rng(0))
        arm.open(hand)
        hand.command(info.q_grip)
        hand.advance(hand.time + 0.5)
        hand.on_phase("track")
        arm.move(np.array([0.0, 0.0, 0.006]), 0.3)  # lifted, as a text starts
        hand.advance(hand.time + 0.5)
        arm.move(np.zeros(3), 0.3)  # set down: a guarded lowering, `press` into the sheet
        hand.advance(hand.time + 0.8)
        target = hand.sheet_top() - arm.info.press
        q = info.q_grip.copy()
        q[info.joints.index(joint)] += dq
        hand.command(q)
        hand.advance(hand.time + 1.0)  # one call: the servo acts every 20 ms anyway
        hand.read()
        out = float(hand.true_tip()[2]) - target, hand.touching()
        hand.close()
        return out

    moves = (("thumb_cmc_flex", 0.1), ("index_mcp_abd", 0.1), ("middle_mcp_flex", 0.1))
    held = [tip_after(0.1, j, dq) for j, dq in moves]
    assert all(abs(dz) < 1e-4 and touching for dz, touching in held), held
    free = [tip_after(0.0, j, dq) for j, dq in moves]
    assert free[0][0] > 2e-3 and not free[0][1], free  # lifted off: no ink
    assert free[1][0] > 5e-4 and not free[1][1], free
    assert free[2][0] < -3e-4, free  # pushed 0.3 mm further in


def test_a_pen_set_down_after_a_large_height_correction_is_still_set_down():
    """The guarded lowering corrects the arm's height by wherever the uncontrolled height
    has taken the tip; when that correction is larger than the lift, the lifted mount sits
    below the plan's writing height, and the next lowering must still be seen as one (it
    was compared with where the mount was, and orca-sim on XC330 servos then wrote strokes
    in the air: 21-31 % of an A-Z). A stand-in hand whose tip is 9 mm above the mount."""
    import dataclasses

    from jacctl_hands.mujoco.arm import SimArm

    class Mount:
        def __init__(self):
            self.z, self.holds, self.targets = np.zeros(3), 0, []

        def offset(self, t):
            return self.z.copy()

        def move(self, t, target, duration):
            self.z = np.asarray(target, float).copy()
            self.targets.append(self.z.copy())

        def hold_height(self, error, tau, vmax):
            self.holds += 1

    class Hand:
        axes, time, tip_id = "xy", 0.0, 0

        def __init__(self):
            self.mount = Mount()

        def raise_sheet(self):
            pass

        def sheet_top(self):
            return 0.0

        def true_tip(self):
            return self.mount.z + np.array([0.0, 0.0, 0.009])

    arm = SimArm(SimArm.Config(follow_s=0.1))  # the servo on: each lowering starts it
    arm.hand = Hand()
    arm.info = dataclasses.replace(arm.info, press=0.001)
    for o in ((0.0, 0.0, -0.001), (0.0, 0.0, 0.005), (0.004, 0.0, 0.005), (0.004, 0.0, -0.001)):
        arm.move(np.array(o), 0.3)
    m = arm.hand.mount
    assert m.holds == 2  # both lowerings guarded and held
    assert np.isclose(m.targets[-1][2], -0.010)  # the tip 1 mm into the sheet again
    assert m.targets[1][2] - m.targets[0][2] == pytest.approx(0.006)  # a 6 mm lift

