"""Planner decision latency: ``epsilon-gym bench planner`` (see ``epsilon_gym.planner_bench``).

    python benchmarks/bench_planner.py [--planners eudm,eudm-nocfb,mpdm] [--scenes 30] [--json PATH]
"""

import sys

from epsilon_gym.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "planner", *sys.argv[1:]]))
