"""The command line as a user types it: bad input is one line and a non-zero exit."""

import json
import subprocess
import sys

import pytest

from jacctl import JacctlError
from jacctl.cli import main


def jacctl(*args, **kw):
    return subprocess.run([sys.executable, "-m", "jacctl.cli", *args], capture_output=True,
                          text=True, timeout=300, **kw)


def test_plugins_lists_every_kind():
    r = jacctl("plugins")
    assert r.returncode == 0
    kinds = {line.split()[0]: line.split()[1] for line in r.stdout.splitlines()}
    names = set(r.stdout.split())
    assert {"hand", "sensor", "estimator", "controller", "task"} <= set(kinds)
    assert {"shadow", "ground-truth", "rls", "kalman", "damped-pinv", "circle"} <= names


def test_unknown_hand_is_one_line_naming_the_known_ones():
    r = jacctl("run", "--hand", "nosuch")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown hand 'nosuch'" in lines[0] and "shadow" in lines[0]
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize(
    "arg, expected",
    [
        ("estimator.forgetting=1.5", "estimator.forgetting=1.5 is out of range: allowed (0, 1]"),
        ("estimator.nosuch=1", "unknown field estimator.nosuch"),
        ("run.seed=-1", "run.seed=-1 is out of range"),
        ("estimator=3", "expected kind.field=value"),
    ],
)
def test_bad_set_fails_before_anything_moves(arg, expected, tmp_path):
    r = jacctl("run", "--set", arg, "--out", str(tmp_path / "r"))
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [f"error: {expected}"] or expected in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()  # nothing ran


def test_bad_config_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[estimator\nr = 1")
    r = jacctl("run", "--config", str(bad))
    assert r.returncode == 2 and "not valid TOML" in r.stderr
    r = jacctl("run", "--config", str(tmp_path / "missing.toml"))
    assert r.returncode == 2 and "does not exist" in r.stderr


def test_missing_shadow_extra_names_the_pip_command(monkeypatch, capsys, tmp_path):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "gymnasium_robotics" else real(name, *a))
    with pytest.raises(SystemExit) as exc:
        main(["run", "--quiet", "--out", str(tmp_path / "r")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: the shadow hand needs the gymnasium-robotics model files: "
                   "pip install 'jacctl[shadow]'"]


@pytest.mark.slow
def test_third_party_task_package_runs_through_the_cli(tmp_path):
    # tests/plugin_example is a separate distribution (jacctl-square) installed by pip
    # wrist assisted: the square runs +x first from the tip, and Shadow's fingers alone
    # reach only 3 mm along +x from the grip (their reach box is placed for the circle)
    r = jacctl("run", "--task", "square", "--duration", "12", "--seed", "1", "--quiet",
               "--set", "hand.fingers_only=false", "--out", str(tmp_path / "sq"))
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "sq" / "summary.json").read_text())
    assert s["task"] == "square" and s["status"] == "completed"
    assert s["steps_seen"] == s["steps"] > 1000  # its jacctl_step hook saw every step
    assert s["metrics"]["mean_xy_mm"] < 0.5
    assert "mean_xy_mm" in r.stdout  # the metrics table


def test_jacctl_error_is_the_user_error_family():
    from jacctl import ConfigError, PluginError

    assert issubclass(ConfigError, JacctlError) and issubclass(PluginError, JacctlError)


def test_bad_push_force_is_one_line(tmp_path):
    r = jacctl("run", "--set", "hand.push_force=1,2", "--out", str(tmp_path / "r"))
    assert r.returncode == 2 and "hand.push_force=(1.0, 2.0): expected 3 numbers" in r.stderr
    assert not (tmp_path / "r").exists()


def test_no_camera_is_one_line_before_the_hand_moves(tmp_path):
    r = jacctl("run", "--sensor", "aruco", "--set", "sensor.source=webcam",
               "--set", "sensor.device=/dev/video99", "--out", str(tmp_path / "r"))
    assert r.returncode == 2
    last = r.stderr.strip().splitlines()[-1]
    assert last == "error: no camera attached: /dev/video99 does not exist"
    assert not (tmp_path / "r").exists()  # the run never started: no folder is left


def test_disturb_shorthand_maps_onto_config_fields():
    from jacctl.cli import parse_disturb

    assert parse_disturb("push:5:1,0,0") == {"hand": {"push_at": "5", "push_force": "1,0,0"}}
    assert parse_disturb("push:5:0,2,0:0.2")["hand"]["push_s"] == "0.2"
    assert parse_disturb("outliers:0.05:0.01") == {
        "sensor": {"outliers": "0.05", "outlier_size": "0.01"}}
    assert parse_disturb("dropouts:0.1") == {"sensor": {"dropouts": "0.1"}}
    with pytest.raises(JacctlError, match="unknown kind 'shove'"):
        parse_disturb("shove:1")
    with pytest.raises(JacctlError, match=r"expected push:T:FX,FY,FZ\[:DUR\]"):
        parse_disturb("push:5")


def _main(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    return e.value.code, capsys.readouterr().err.strip().splitlines()


@pytest.mark.parametrize(
    "args, toml, expected",
    [
        (["--seed", "99999999999999999999"], None, "run.seed=99999999999999999999 is out of range"),
        (["--set", "run.seed=1e400"], None, "run.seed='1e400': expected an integer"),
        (["--set", "hand.push_force=nan,0,0"], None, "expected a finite number"),
        (["--set", "sensor.rate=1e-9"], None, "the loop needs at least one update every 1 s"),
        ([], b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe", "is not a TOML text file"),
        ([], b"[hand]\npush_force = 5\n", "hand.push_force=5: expected a list"),
        ([], b"[run]\nduration = 1e9\n", "run.duration=1000000000.0 is out of range"),
        (["--set", "run.sweep_s=1e9"], None, "run.sweep_s=1000000000.0 is out of range"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_no_folder(tmp_path, capsys, args, toml, expected):
    if toml is not None:
        (tmp_path / "c.toml").write_bytes(toml)
        args = [*args, "--config", str(tmp_path / "c.toml")]
    code, err = _main(["run", *args, "--out", str(tmp_path / "r"), "--quiet"], capsys)
    assert code == 2 and len(err) == 1 and expected in err[0], err
    assert not (tmp_path / "r").exists()


def test_an_unwritable_out_is_one_line(tmp_path, capsys, monkeypatch):
    import jacctl.runlog as rl

    real = rl.os.open

    def deny(path, *a, **kw):  # as a read-only folder does (root ignores the mode bits)
        if str(path).startswith(str(tmp_path / "ro")):
            raise PermissionError(13, "Permission denied")
        return real(path, *a, **kw)

    (tmp_path / "ro").mkdir()
    monkeypatch.setattr(rl.os, "open", deny)
    code, err = _main(["run", "--out", str(tmp_path / "ro"), "--quiet"], capsys)
    assert code == 2 and err == [f"error: cannot write to run folder {tmp_path / 'ro'}: "
                                 "Permission denied"]
    assert list((tmp_path / "ro").iterdir()) == []
