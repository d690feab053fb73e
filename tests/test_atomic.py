"""The one atomic writer: complete outputs or none, no temporary files left behind."""

import json

import pytest

from epsilon_gym import atomic


def _listing(folder):
    return sorted(p.name for p in folder.iterdir())


def test_files_are_replaced_whole_or_not_at_all(tmp_path):
    path = tmp_path / "sub" / "a.json"
    atomic.write_json(path, {"x": 1}, indent=2)
    assert json.loads(path.read_text()) == {"x": 1}
    with pytest.raises(RuntimeError), atomic.atomic_path(path) as tmp:
        assert tmp.parent == path.parent and tmp.suffix == ".json" and tmp.name.startswith(".")
        tmp.write_text("half")
        raise RuntimeError("killed mid-write")
    assert json.loads(path.read_text()) == {"x": 1}
    assert _listing(path.parent) == ["a.json"]
    atomic.write_text(path, "new")
    atomic.write_bytes(tmp_path / "b.bin", b"\x00\x01")
    assert path.read_text() == "new" and (tmp_path / "b.bin").read_bytes() == b"\x00\x01"


def test_directories_move_into_place(tmp_path):
    final = tmp_path / "chunk"
    with atomic.atomic_path(final) as tmp:
        (tmp / "data").mkdir(parents=True)
        (tmp / "data" / "f.txt").write_text("ok")
    assert (final / "data" / "f.txt").read_text() == "ok"
    with pytest.raises(ValueError), atomic.atomic_path(tmp_path / "other") as tmp:
        tmp.mkdir()
        raise ValueError
    assert _listing(tmp_path) == ["chunk"]
    with pytest.raises(FileNotFoundError, match="nothing was written"), \
            atomic.atomic_path(tmp_path / "empty"):
        pass


def test_append_line_and_writable_dir(tmp_path):
    log = tmp_path / "log.jsonl"
    with open(log, "a") as f:
        atomic.append_line(f, '{"a": 1}')
        atomic.append_line(f, '{"a": 2}')
    assert log.read_text() == '{"a": 1}\n{"a": 2}\n'
    assert atomic.writable_dir(tmp_path / "new", "--out").is_dir()
    with pytest.raises(ValueError, match="--out .* is a file"):
        atomic.writable_dir(log)
    with pytest.raises(ValueError, match="--dir .* cannot be created"):
        atomic.writable_dir(log / "x", "--dir")
