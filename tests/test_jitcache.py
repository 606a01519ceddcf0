"""The compiled-code cache key covers every source file of every subpackage; folders of other
versions that no process has used for a month are removed."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from slampilot import _jitcache


def _tree(root, files):
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)


def test_key_changes_with_a_nested_module(tmp_path):
    _tree(tmp_path, {"__init__.py": "", "sim/__init__.py": "", "sim/kernel.py": "x = 1\n",
                     "models/ekf.py": "y = 2\n"})
    before = _jitcache.source_hash(tmp_path)
    assert _jitcache.source_hash(tmp_path) == before  # deterministic
    (tmp_path / "sim" / "kernel.py").write_text("x = 2\n")
    changed = _jitcache.source_hash(tmp_path)
    assert changed != before
    (tmp_path / "models" / "ekf.py").write_text("y = 3\n")
    assert _jitcache.source_hash(tmp_path) != changed


def test_key_depends_on_paths_not_only_contents(tmp_path):
    _tree(tmp_path / "a", {"models/x.py": "z = 1\n"})
    _tree(tmp_path / "b", {"sim/x.py": "z = 1\n"})
    assert _jitcache.source_hash(tmp_path / "a") != _jitcache.source_hash(tmp_path / "b")


def test_caches_are_ignored(tmp_path):
    _tree(tmp_path, {"m.py": "a = 1\n"})
    before = _jitcache.source_hash(tmp_path)
    _tree(tmp_path, {"__pycache__/m.cpython-311.py": "junk\n"})
    assert _jitcache.source_hash(tmp_path) == before


def test_the_package_hash_covers_its_subpackages():
    files = {p.relative_to(_jitcache.PACKAGE_ROOT).as_posix()
             for p in _jitcache.source_files()}
    for rel in ("sim/kernel.py", "models/ekf.py", "models/follower.py", "learning/svm.py"):
        assert rel in files


def _aged(folder, days):
    folder.mkdir(parents=True)
    (folder / "kernel.nbi").write_text("index")
    t = time.time() - days * 86400
    os.utime(folder, (t, t))
    return folder


def test_folders_unused_for_a_month_are_removed(tmp_path):
    keep = _aged(tmp_path / "numba-current", 400)  # the running version's, however old
    old = _aged(tmp_path / "numba-0ld", 31)
    recent = _aged(tmp_path / "numba-recent", 29)
    other = _aged(tmp_path / "not-numba", 400)  # not ours to remove
    removed = _jitcache.prune_stale(tmp_path, keep=keep)
    assert removed == [old] and not old.exists()
    assert keep.exists() and recent.exists() and other.exists()
    assert _jitcache.prune_stale(tmp_path / "missing", keep=keep) == []


def test_a_process_marks_its_folder_used_and_prunes_the_others(tmp_path):
    """In a fresh process (the package configures its cache on import): the stale folder of
    another version goes, the running version's folder is created and marked used now."""
    base = tmp_path / "cache"
    stale = _aged(base / "slampilot" / "numba-0123456789abcdef", 60)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(base)
    before = time.time()
    r = subprocess.run([sys.executable, "-c", "import slampilot._jitcache as j; "
                        "print(j.FOLDER)"], env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    folder = base / "slampilot" / f"numba-{_jitcache.source_hash()}"
    assert r.stdout.strip() == str(folder)
    assert not stale.exists()
    assert folder.stat().st_mtime >= before - 1
