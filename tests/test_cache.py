"""jacctl.cache: results kept by content between processes, and the scene's camera view
search, which every MuJoCo scene build with markers would otherwise repeat."""

from pathlib import Path

import numpy as np
import pytest

from jacctl import cache


def test_key_follows_content_not_identity(tmp_path):
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("x = 1\n")
    b.write_text("x = 1\n")
    assert cache.key(a, 1.0, "s") == cache.key(b, 1.0, "s")  # a file counts by its contents
    k = cache.key(a, 1.0, "s")
    a.write_text("x = 2\n")
    assert cache.key(a, 1.0, "s") != k  # the code changed: a miss
    assert cache.key(b"ab", b"c") != cache.key(b"a", b"bc")  # parts do not run together
    assert cache.key(np.zeros(3).tobytes()) != cache.key(np.zeros(4).tobytes())


def test_store_and_load_round_trip_and_an_unwritable_cache_is_skipped(tmp_path, monkeypatch):
    monkeypatch.setenv("JACCTL_CACHE_DIR", str(tmp_path / "c"))
    assert cache.load("views", "k1") is None
    assert cache.store("views", "k1", {"a": [1.5, 2]}) == tmp_path / "c" / "views" / "k1.json"
    assert cache.load("views", "k1") == {"a": [1.5, 2]}
    assert list((tmp_path / "c" / "views").glob("*.tmp")) == []
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("JACCTL_CACHE_DIR", str(tmp_path / "file"))  # not a folder
    assert cache.store("views", "k1", {}) is None and cache.load("views", "k1") is None


def test_folder_follows_xdg_then_home(tmp_path, monkeypatch):
    monkeypatch.delenv("JACCTL_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.folder() == tmp_path / "xdg" / "jacctl"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache.folder() == Path(tmp_path / "home" / ".cache" / "jacctl")


@pytest.mark.slow
def test_a_scene_view_is_searched_once_then_read_back(tmp_path, monkeypatch):
    """The first build searches and stores the view; a later process (here: the in-process
    copy dropped) reads it back without searching and builds the same scene."""
    pytest.importorskip("orca_sim", exc_type=ImportError)
    from jacctl_hands.markers import geometry, scene

    from jacctl import PluginManager

    monkeypatch.setenv("JACCTL_CACHE_DIR", str(tmp_path / "c"))
    monkeypatch.setattr(scene, "_VIEWS", {})
    cls = PluginManager().get("hand", "orca-sim").factory
    first, _ = cls(cls.Config(markers=True))._build()
    assert len(list((tmp_path / "c" / "views").glob("*.json"))) == 1
    monkeypatch.setattr(scene, "_VIEWS", {})

    def no_search(*a, **k):
        raise AssertionError("searched again")

    monkeypatch.setattr(scene, "_choose_scene_view", no_search)
    second, _ = cls(cls.Config(markers=True))._build()
    assert geometry(second) == geometry(first)  # the same view from the same numbers
    np.testing.assert_array_equal(second.cam_pos, first.cam_pos)
