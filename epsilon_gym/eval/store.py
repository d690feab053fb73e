"""``episodes.jsonl``: one JSON line per finished episode, appended, flushed and fsynced.

An episode's key is ``(agent, env_id, seed, config_hash, fingerprint)`` (the fingerprint: the
effective env config and an ``sb3:`` model file's content). Loading keeps the first record of
each key and drops a truncated last line. See docs/design/eval.md.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Iterable
from pathlib import Path

from ..atomic import append_line, write_text

EPISODES_FILE = "episodes.jsonl"
Key = tuple[str, str, int, str, str]


def canonical_config(config: dict) -> str:
    """The config as canonical JSON (sorted keys, no spaces): the input of ``config_hash``."""
    return json.dumps(config, sort_keys=True, separators=(",", ":"))


def config_hash(config: dict) -> str:
    """12 hex digits of the SHA-1 of the canonical config JSON."""
    return hashlib.sha1(canonical_config(config).encode()).hexdigest()[:12]


def record_key(record: dict) -> Key:
    """The key of a stored record (see the module docstring)."""
    return (record["agent"], record["env_id"], int(record["seed"]), record["config_hash"],
            record.get("fingerprint", ""))


def file_sha1(path: str | os.PathLike) -> str:
    """12 hex digits of the SHA-1 of a file's bytes."""
    h = hashlib.sha1()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:12]


def to_json_value(x):
    """NaN and infinities become ``null`` (strict JSON); numpy scalars become Python numbers."""
    if isinstance(x, dict):
        return {k: to_json_value(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_json_value(v) for v in x]
    if hasattr(x, "item") and not isinstance(x, (str, bytes)):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


class EpisodeStore:
    """Append-only JSONL of episode records in ``out_dir``."""

    def __init__(self, out_dir: str | os.PathLike):
        self.path = Path(out_dir) / EPISODES_FILE
        self._file = None

    def load(self, repair: bool = False) -> list[dict]:
        """The stored records, first of each key, in file order. Unparsable lines (a kill during
        a write) are skipped; ``repair=True`` rewrites the file without them so appends stay
        line-aligned."""
        if not self.path.exists():
            return []
        text = self.path.read_text()
        records, seen, bad = [], set(), 0
        for line in text.splitlines():
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
                key = record_key(rec)
            except (json.JSONDecodeError, KeyError, TypeError, ValueError):
                bad += 1
                continue
            if key not in seen:
                seen.add(key)
                records.append(rec)
        if repair and (bad or (text and not text.endswith("\n"))):
            write_text(self.path, "".join(json.dumps(r) + "\n" for r in records))
        return records

    def append(self, record: dict) -> None:
        """Append one record durably (write + flush + fsync)."""
        if self._file is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "a")
        append_line(self._file, json.dumps(to_json_value(record), allow_nan=False))

    def extend(self, records: Iterable[dict]) -> None:
        for r in records:
            self.append(r)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> EpisodeStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
