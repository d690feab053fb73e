"""``epsilon-gym collect``: record expert demonstrations as a Minari dataset.

Examples::

    epsilon-gym collect --agent eudm --env epsilon_gym/Highway-v0 --episodes 200 \\
        --out runs/demos --workers 2
    epsilon-gym collect ... --resume          # continue an interrupted collection
    MINARI_DATASETS_PATH=runs/demos python -c "import minari; \\
        print(minari.load_dataset('epsilon_gym/highway/eudm-v0').total_episodes)"
"""

from __future__ import annotations

import argparse
import json
import sys

from .options import add_env_config, env_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``collect`` options to ``parser``."""
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = "examples:" + __doc__.split("Examples::", 1)[1]
    parser.add_argument("--agent", default="eudm", help="expert agent name (default: eudm)")
    parser.add_argument("--env", default="epsilon_gym/Highway-v0", metavar="ID")
    parser.add_argument("--episodes", type=int, required=True, metavar="N")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="Minari datasets root (use as MINARI_DATASETS_PATH to load)")
    parser.add_argument("--workers", type=int, default=1, help="parallel processes (default: 1)")
    parser.add_argument("--seed", type=int, default=0,
                        help="episode i uses seed SEED + i (default: 0; the dev/test suites use "
                             "1000-1049 and 20000-20199)")
    add_env_config(parser)
    parser.add_argument("--resume", action="store_true", help="continue an interrupted run")
    parser.add_argument("--chunk-size", type=int, default=10, metavar="K",
                        help="episodes per chunk, the unit of parallelism and resume (default: 10)")
    parser.add_argument("--dataset-id", default="", metavar="ID",
                        help="Minari dataset id (default: epsilon_gym/<scenario>/<agent>-v0)")
    parser.add_argument("--noise", type=float, default=0.0, metavar="STD",
                        help="DART: execute the expert action plus Gaussian noise of this std "
                             "(clipped to the action space; continuous actions only) while "
                             "recording the clean expert action (default: 0)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    """Run ``epsilon-gym collect``; 0 on success."""
    from ..train.collect import CollectSpec, collect
    from ..train.datasets import load_dataset

    spec = CollectSpec(agent=args.agent, env_id=args.env, episodes=args.episodes, seed=args.seed,
                       env_config=env_config(args), chunk_size=args.chunk_size,
                       dataset_id=args.dataset_id, noise=args.noise)
    try:
        path = collect(spec, args.out, workers=args.workers, resume=args.resume,
                       progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished chunks are kept under {args.out}; rerun the same command "
              "with --resume to continue", file=sys.stderr)
        return 130
    ds = load_dataset(path)
    stats = json.loads((path / "collect_stats.json").read_text())
    print(f"wrote {spec.dataset_id}: {ds.total_episodes} episodes, {ds.total_steps} steps, "
          f"{stats['wall_time_s']:.1f} s -> {path}")
    print(f"load it with: MINARI_DATASETS_PATH={args.out} minari.load_dataset({spec.dataset_id!r})")
    return 0
