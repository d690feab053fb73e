"""Make ``eval_fake_env`` importable here and in spawned/forkserver workers (they inherit
``sys.path``)."""

import sys
from pathlib import Path

HERE = str(Path(__file__).resolve().parent)
if HERE not in sys.path:
    sys.path.insert(0, HERE)
