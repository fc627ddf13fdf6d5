"""examples/jacctl-hand-example, the package docs/new-hand.md builds, installed with pip the
way a third party's is, and run; and the shipped grasps remade by ``jacctl grasp``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "jacctl-hand-example"
HANDS = ROOT / "hands" / "jacctl_hands"

pytest.importorskip("aiowuji")


def _jacctl(*args, env=None, cwd=None):
    return subprocess.run([sys.executable, "-m", "jacctl.cli", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=300)


@pytest.mark.slow
def test_the_example_package_installs_with_pip_and_runs(tmp_path):
    """pip installs it (into a folder of its own, --no-deps: jacctl is already here); its
    entry point, description and shipped grasp file are found from the installed copy."""
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                        "--target", str(site), str(EXAMPLE)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert (site / "jacctl_hand_example" / "grasp.json").exists()  # package data
    env = dict(os.environ, PYTHONPATH=str(site), HOME=str(tmp_path / "home"))
    r = _jacctl("plugins", "--kind", "hand", env=env, cwd=tmp_path)
    assert "example-wuji" in r.stdout, r.stdout + r.stderr
    r = _jacctl("run", "--hand", "example-wuji", "--duration", "10", "--quiet", "--no-figures",
                "--out", str(tmp_path / "run"), env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["status"] == "completed" and s["hand"] == "example-wuji", s["reason"]
    r = _jacctl("grasp", "--hand", "example-wuji", "--render", str(tmp_path / "g.png"),
                env=env, cwd=tmp_path)
    assert r.returncode == 0 and (tmp_path / "g.png").stat().st_size > 1000, r.stderr


@pytest.mark.slow
@pytest.mark.parametrize("hand,folder,file,args", [
    ("wuji", "wuji", "grasp.json", []),
    ("shadow", "shadow", "grasp.json", ["--wrist-assisted"]),
    ("shadow", "shadow", "grasp_fingers.json", [])])
def test_jacctl_grasp_remakes_the_shipped_grasp(tmp_path, hand, folder, file, args):
    """The generators are deterministic: the same file as shipped, apart from the wall time
    and the validation report (the shipped wrist-assisted Shadow file has none)."""
    pytest.importorskip("gymnasium_robotics")
    out = tmp_path / "g.json"
    r = _jacctl("grasp", "--hand", hand, "--out", str(out), *args, env=dict(
        os.environ, HOME=str(tmp_path)))
    assert r.returncode == 0, r.stderr
    made = json.loads(out.read_text())
    shipped = json.loads((HANDS / folder / file).read_text())
    for k in ("search_wall_s", "validation"):
        made.pop(k, None), shipped.pop(k, None)
    assert made.keys() == shipped.keys()
    _assert_same(made, shipped, "grasp")


def _assert_same(made, shipped, where: str) -> None:
    """Equal up to the floating-point noise of the solver and the BLAS kernel, nested values
    too: names and flags exactly, each numeric array within 0.1 % of its own magnitude (a
    different processor's kernel moved the remade qpos by 5e-7 rad and the scene's mount by
    1e-9 m; files round some arrays to 3-5 digits, so one rounding unit can flip too)."""
    if isinstance(shipped, dict):
        assert isinstance(made, dict) and made.keys() == shipped.keys(), where
        for k in shipped:
            _assert_same(made[k], shipped[k], f"{where}.{k}")
        return
    try:
        want = np.asarray(shipped, float)
    except (TypeError, ValueError):  # names, lists of mixed things: exactly
        assert made == shipped, where
        return
    if isinstance(shipped, bool) or want.size == 0:
        assert made == shipped, where
        return
    got = np.asarray(made, float)
    assert got.shape == want.shape, where
    tol = 1e-9 + 1e-3 * float(np.max(np.abs(want)))
    np.testing.assert_allclose(got, want, rtol=0, atol=tol, err_msg=where)


def _blocks(md: str) -> list[str]:
    parts = md.split("```")
    return [p.split("\n", 1)[1] for p in parts[1::2]]


def test_new_hand_md_shows_the_example_package_exactly():
    """The walkthrough's code blocks are the example's files (its hand.toml without the
    first comment line, its __init__.py without the module docstring)."""
    blocks = _blocks((ROOT / "docs" / "new-hand.md").read_text())
    pkg = EXAMPLE / "jacctl_hand_example"
    toml = (pkg / "hand.toml").read_text().split("\n", 1)[1]
    init = (pkg / "__init__.py").read_text()
    init = init[init.index('"""', 3) + 4:].lstrip("\n")
    for text in (toml, init, (EXAMPLE / "pyproject.toml").read_text()):
        assert text in blocks, text[:80]
