"""Reading env-config overrides given on the command line (one parser for every subcommand)."""

from __future__ import annotations

import json
from pathlib import Path


def parse_json_config(text: str, option: str = "--config") -> dict:
    """A JSON object given inline (``'{"duration": 10}'``) or as a path to a .json file."""
    if text.strip().startswith("{"):
        src = text
    elif Path(text).is_file():
        src = Path(text).read_text()
    else:
        raise ValueError(f"{option} must be a JSON object or a .json file, got {text!r}")
    try:
        value = json.loads(src)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{option} is not valid JSON: {exc}") from None
    if not isinstance(value, dict):
        raise ValueError(f"{option} must be a JSON object")
    return value
