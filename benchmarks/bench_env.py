"""Env throughput: epsilon_gym/Highway-v0 vs highway-env's highway-v0 and highway-fast-v0.

Same as ``epsilon-gym bench env``; run ``python benchmarks/bench_env.py --json out.json``.
"""

import sys

from epsilon_gym.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "env", *sys.argv[1:]]))
