"""The option vocabulary shared by the subcommands: ``--env-config JSON-or-path`` (env config
overrides) and the one parser of JSON objects given on the command line."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

ENV_CONFIG_HELP = "env config overrides: a JSON object or the path of a .json file"


def parse_json_config(text: str, option: str = "--env-config") -> dict:
    """A JSON object given inline (``'{"duration": 10}'``) or as a path to a .json file;
    ``ValueError`` naming ``option`` otherwise."""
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


def add_env_config(parser: argparse.ArgumentParser, help_text: str = ENV_CONFIG_HELP) -> None:
    """Add ``--env-config JSON`` (default ``{}``) to ``parser``."""
    parser.add_argument("--env-config", default="{}", metavar="JSON", help=help_text)


def env_config(args: argparse.Namespace) -> dict:
    """The parsed ``--env-config`` of ``args``."""
    return parse_json_config(args.env_config, "--env-config")


def write_report(path: str | None, report: dict) -> None:
    """Write ``report`` as JSON to ``path`` (``--json``) when given, and say so."""
    if path:
        from ..atomic import write_json

        write_json(path, report, indent=2, default=float)
        print(f"wrote {path}")
