import atexit
import os
import shutil
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")
# One cache folder for the whole session (jacctl.cache), inherited by the runs the tests start
# as subprocesses: a scene's camera view is searched once per session, not once per build,
# and nothing is read from or left in the user's own cache.
if "JACCTL_CACHE_DIR" not in os.environ:
    os.environ["JACCTL_CACHE_DIR"] = tempfile.mkdtemp(prefix="jacctl-test-cache-")
    atexit.register(shutil.rmtree, os.environ["JACCTL_CACHE_DIR"], True)


# ------------------------------------------------------------------ test order under xdist
# With a few workers the suite's wall time is set by whichever long test starts last: a 60 s
# grasp remake picked up near the end runs alone while the other workers idle. So under xdist
# the tests run longest first (longest-processing-time order), dealt round-robin into one
# block per worker: xdist's worksteal gives each worker one contiguous block and steals from
# a block's end, so every worker starts with its share of the long tests and what is left to
# steal at the end is short. A test's weight is its last measured duration (setup + call +
# teardown, kept in pytest's cache by the controller, .pytest_cache/v/jacctl/durations); a
# test never measured (a fresh clone) weighs its LONGEST_S entry, else SLOW_S if marked
# slow, else FAST_S. The order changes nothing a test asserts (each test sets up what it
# needs). Without xdist the order is the files' own.
DURATIONS_KEY = "jacctl/durations"
SLOW_S, FAST_S = 10.0, 0.5
#: the longest tests as measured on the 2-core machine (s, one worker's share of the CPUs),
#: for a run without measured durations (CI's fresh clone); an id without [case] covers its
#: cases
LONGEST_S = {
    "tests/test_hand_package.py::test_jacctl_grasp_remakes_the_shipped_grasp"
    "[shadow-shadow-grasp_fingers.json-args2]": 62.0,
    "tests/test_hand_package.py::test_jacctl_grasp_remakes_the_shipped_grasp": 20.0,
    "tests/test_serve_e2e.py::test_circle_through_the_pty_and_the_stream": 42.0,
    "tests/test_eval.py::test_ray_backend_gives_the_local_table": 37.0,
    "tests/test_hands_sim.py::test_jacctl_grasp_makes_a_grasp_a_toml_hand_runs_with": 31.0,
    "tests/test_aruco_loop.py::test_vision_closes_the_loop": 30.0,
    "tests/test_serve_e2e.py::test_virtual_hand_killed_mid_run": 25.0,
    "tests/test_hands_sim.py::test_orca_sim_writes_a_circle": 22.0,
    "tests/test_shadow_e2e.py::test_default_circle_is_accurate": 21.0,
}


def _workers() -> int:
    try:
        return int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    except ValueError:
        return 1


def pytest_collection_modifyitems(config, items):
    n = _workers()
    if n < 2 or getattr(config, "cache", None) is None:
        return
    known = config.cache.get(DURATIONS_KEY, {})

    def weight(item) -> float:
        if item.nodeid in known:
            return float(known[item.nodeid])
        for key in (item.nodeid, item.nodeid.split("[")[0]):
            if key in LONGEST_S:
                return LONGEST_S[key]
        return SLOW_S if item.get_closest_marker("slow") else FAST_S

    # tests that share a module- or class-scoped fixture stay together, in their files'
    # order, and weigh their sum: split, each would make the fixture (the ChArUco views: 8 s)
    units: dict = {}
    for it in items:
        defs = getattr(getattr(it, "_fixtureinfo", None), "name2fixturedefs", {})
        shared = sorted(name for name, fd in defs.items()
                        if fd and fd[-1].scope in ("class", "module", "package"))
        units.setdefault((it.path, tuple(shared)) if shared else it.nodeid, []).append(it)
    ranked = sorted(units.values(), key=lambda u: sum(map(weight, u)), reverse=True)  # stable
    items[:] = [it for k in range(n) for u in ranked[k::n] for it in u]


_measured: dict[str, float] = {}


def pytest_runtest_logreport(report):
    if not hasattr(report, "duration"):
        return
    _measured[report.nodeid] = _measured.get(report.nodeid, 0.0) + float(report.duration)


def pytest_sessionfinish(session):
    config = session.config
    if hasattr(config, "workerinput") or getattr(config, "cache", None) is None \
            or not _measured:
        return      # the controller (or a run without xdist) keeps the durations
    known = config.cache.get(DURATIONS_KEY, {})
    known.update({k: round(v, 2) for k, v in _measured.items()})
    config.cache.set(DURATIONS_KEY, known)
