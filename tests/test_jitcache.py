"""The compiled-code cache key covers every source file of every subpackage."""

from __future__ import annotations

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
