"""An API that survives an upgrade: what the previous release's docs told a hand package to
import still imports (with a DeprecationWarning naming its new home), the description takes
the old ``task``, and tests/old_hand_package, that release's example package as it was,
loads and writes a circle with deprecation notes only."""

from __future__ import annotations

import dataclasses
import importlib
import json
import logging
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import jacctl

ROOT = Path(__file__).resolve().parents[1]
OLD = ROOT / "tests" / "old_hand_package"

#: what the previous release's docs/new-hand.md, docs/plugins.md and example package
#: imported from jacctl_hands (git show f0b30a8^1:docs/new-hand.md)
OLD_DOCS = {
    "jacctl_hands.grasp": ["HandDescription", "DEFAULT_SCENE", "SEARCH"],
    "jacctl_hands.mjcf_hand": ["DescribedHand", "HandDescription", "DescribedHandConfig",
                               "PackagedHand", "DEFAULT_GAINS"],
    "jacctl_hands.mujoco_hand": ["MujocoHand", "MujocoHandConfig", "Grasp"],
}


def _shim_names(module: str) -> list[str]:
    """Every name a shim serves (its table), whether or not the docs named it."""
    return sorted(importlib.import_module(module).__getattr__.moved)


@pytest.mark.parametrize("module", sorted(OLD_DOCS))
def test_every_old_name_imports_with_a_warning_naming_its_home(module):
    mod = importlib.import_module(module)
    names = _shim_names(module)
    assert set(OLD_DOCS[module]) <= set(names)
    for name in names:
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            value = getattr(mod, name)
        (w,) = seen
        assert w.category is DeprecationWarning and w.filename == __file__, (name, w)
        home = str(w.message).split(" from ")[1].split(" ")[0]
        assert getattr(importlib.import_module(home), name) is value, name
        if name in OLD_DOCS[module]:  # the documented ones are in the one API module
            assert home == "jacctl_hands.api", (name, home)


def test_a_name_that_is_gone_says_where_to_look_in_one_line():
    import jacctl_hands.grasp as old

    with pytest.raises(AttributeError) as err:
        old.description_asdict
    msg = str(err.value)
    assert "\n" not in msg and "jacctl_hands.api" in msg and "description_asdict" in msg


def test_the_description_takes_the_old_task_with_the_cli_note(caplog):
    from jacctl_hands.api import HandDescription

    keys = dict(name="h", model="h.xml", controlled=["a"], thumb="t", fingers=["f"])
    with caplog.at_level(logging.WARNING, logger="jacctl"):
        desc = HandDescription(**keys, task="xy")
        assert desc.axes == "xy" and desc.task == "xy"
        desc.task = "xyz"
        assert desc.axes == "xyz"
        assert HandDescription.from_dict(dict(keys, task="xy")).axes == "xy"
        assert dataclasses.replace(desc, name="g").axes == "xyz"  # no note: no old name used
    notes = [r.getMessage() for r in caplog.records]
    assert notes == ["jacctl: hand description key 'task' is deprecated, use axes = 'xy'",
                     "jacctl: hand description key 'task' is deprecated, use axes = 'xyz'",
                     "jacctl: hand description key 'task' is deprecated, use axes = 'xy'"]
    assert "task" not in {f.name for f in dataclasses.fields(desc)}


def test_the_old_subclass_pattern_gets_a_config_that_works(monkeypatch):
    """The old package's plain Config (its ``task`` meaning the axes) and its ``__init__``
    that only sets ``self.config``: the class gets a DescribedHandConfig, told once."""
    pytest.importorskip("aiowuji")
    from jacctl_hands.api import DescribedHandConfig

    monkeypatch.syspath_prepend(str(OLD))
    sys.modules.pop("jacctl_old_hand_example", None)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        mod = importlib.import_module("jacctl_old_hand_example")
    assert {w.category for w in seen} == {DeprecationWarning}
    told = [str(w.message) for w in seen if "Config" in str(w.message)]
    assert len(told) == 1 and "class Config(DescribedHandConfig)" in told[0], told
    cls = mod.ExampleWuji
    assert issubclass(cls.Config, DescribedHandConfig)
    assert cls.Config().axes == "xyz" and cls.Config().task == ""  # old task -> axes
    pm = jacctl.PluginManager()
    if "old-example-wuji" not in pm.all()["hand"]:  # not installed: register it here
        pm.register(mod)
    hand = pm.build("hand", "old-example-wuji", {"axes": "xy", "max_rate": 0.4,
                                                 "markers": False})
    assert hand.axes == "xy"
    info = hand.open(np.random.default_rng(0))
    assert info.task_axes == "xy" and info.n == 12 and np.all(info.max_rate == 0.4)
    old_style = mod.ExampleWuji()  # the __init__ default: the old Config, made before
    assert not isinstance(old_style.config, DescribedHandConfig) and old_style.axes == "xyz"
    from jacctl_hands.mujoco.legacy import as_config  # what open() does with it first

    cfg = as_config(cls, old_style.config, DescribedHandConfig)
    assert isinstance(cfg, cls.Config) and cfg.axes == "xyz" and cfg.max_rate == 0.5


@pytest.mark.slow
def test_the_old_package_installs_and_writes_a_circle_with_deprecation_notes_only(tmp_path):
    """Installed with pip as its users did, run through the CLI: it completes, and every
    warning on stderr is a DeprecationWarning, every note a deprecation note."""
    pytest.importorskip("aiowuji")
    site, pkg = tmp_path / "site", tmp_path / "pkg"  # a copy: the build leaves files behind
    shutil.copytree(OLD, pkg, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                        "--target", str(site), str(pkg)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    env = dict(os.environ, PYTHONPATH=str(site), HOME=str(tmp_path / "home"))
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "jacctl.cli", "run", "--hand", "old-example-wuji",
                        "--duration", "3", "--set", "run.sweep_s=6", "--set",
                        "hand.markers=false", "--quiet",
                        "--no-figures", "--out", str(out)],
                       capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "completed" and s["hand"] == "old-example-wuji", s["reason"]
    assert s["metrics"]["mean_xy_mm"] < 0.3
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    warned = [ln for ln in lines if "Warning: " in ln]
    assert len(warned) == 3 and all("DeprecationWarning: jacctl" in ln for ln in warned), lines
    for i, ln in enumerate(lines):
        source = i > 0 and "Warning: " in lines[i - 1]  # the line a warning quotes
        assert source or ln in warned or "deprecated" in ln or ln.startswith("jacctl run:"), ln
