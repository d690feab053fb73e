"""``epsilon-gym train {bc,dagger,ppo,dqn,sac}``: train an agent; write its resolved config
(``OUT/config.yml``) and final model (``OUT/model.zip``, an ``sb3:`` agent).

Examples::

    epsilon-gym train bc --env epsilon_gym/Highway-v0 --dataset runs/demos --out runs/bc
    epsilon-gym train dagger --dataset runs/demos --out runs/dagger --expert eudm
    epsilon-gym train ppo --env epsilon_gym/Highway-v0 --out runs/ppo --timesteps 100000
    epsilon-gym train ppo --out runs/ppo64 --n-envs 64            # 64 worlds in one batched env
    epsilon-gym train ppo --out runs/ppo --resume                # continue from the last checkpoint
    epsilon-gym train ppo --out runs/bc_ppo --init-from runs/bc/model.zip
    epsilon-gym train sac --out runs/sac                          # continuous actions
"""

from __future__ import annotations

import argparse
import json
import sys

from .options import add_env_config, env_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``train`` options to ``parser``."""
    from ..train.common import VEC_KINDS

    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = "examples:" + __doc__.split("Examples::", 1)[1]
    parser.add_argument("algo", choices=("bc", "dagger", "ppo", "dqn", "sac"))
    parser.add_argument("--env", default="epsilon_gym/Highway-v0", metavar="ID")
    parser.add_argument("--hyperparams", metavar="FILE",
                        help="YAML overrides of hyperparams/<algo>.yml (a flat mapping)")
    add_env_config(parser, "env config overrides, a JSON object or .json file (merged into "
                           "the hyperparams' env_config)")
    parser.add_argument("--out", required=True, metavar="DIR")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timesteps", type=int, metavar="N", help="ppo/dqn/sac: total env steps")
    parser.add_argument("--dataset", metavar="DIR",
                        help="bc/dagger: Minari dataset (a root from `collect --out`, or a "
                             "dataset folder)")
    parser.add_argument("--expert", metavar="NAME",
                        help="dagger: expert agent (default from the hyperparams: eudm)")
    parser.add_argument("--n-envs", type=int, metavar="N",
                        help="ppo/dqn/sac/dagger: worlds stepped together (default from the "
                             "hyperparams: 2)")
    parser.add_argument("--vec", choices=VEC_KINDS, metavar="KIND",
                        help="ppo/dqn/sac/dagger: native (one batched vector env, default), "
                             "subproc (one process per env) or dummy (envs in sequence)")
    parser.add_argument("--init-from", metavar="ZIP", help="ppo: start from this BC/PPO policy")
    parser.add_argument("--resume", action="store_true",
                        help="continue an interrupted run in --out (RL: newest checkpoint; "
                             "dagger: last round)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _overrides(args: argparse.Namespace) -> dict:
    over: dict = {}
    if args.timesteps is not None:
        if args.algo in ("bc", "dagger"):
            raise ValueError(f"--timesteps does not apply to {args.algo} "
                             "(set epochs/rounds in --hyperparams)")
        if args.timesteps < 1:
            raise ValueError("--timesteps must be >= 1")
        over["n_timesteps"] = args.timesteps
    for flag, key, value in (("--n-envs", "n_envs", args.n_envs), ("--vec", "vec_env", args.vec)):
        if value is None:
            continue
        if args.algo == "bc":
            raise ValueError(f"{flag} does not apply to bc (it trains on a dataset)")
        if key == "n_envs" and value < 1:
            raise ValueError("--n-envs must be >= 1")
        over[key] = value
    env_overrides = env_config(args)
    if env_overrides:
        over["env_config"] = env_overrides
    if args.expert:
        if args.algo != "dagger":
            raise ValueError("--expert applies to dagger only")
        over["expert"] = args.expert
    if args.init_from and args.algo != "ppo":
        raise ValueError("--init-from applies to ppo only")
    if args.dataset and args.algo not in ("bc", "dagger"):
        raise ValueError(f"--dataset does not apply to {args.algo}")
    return over


def main(args: argparse.Namespace) -> int:
    """Run ``epsilon-gym train``; 0 on success."""
    from ..train.config import load_user_config, resolve

    cfg = resolve(args.algo, args.env, load_user_config(args.hyperparams), _overrides(args))
    try:
        if args.algo == "bc":
            from ..train.bc import run_bc

            if not args.dataset:
                raise ValueError("train bc needs --dataset DIR (from `epsilon-gym collect`)")
            metrics = run_bc(args.env, cfg, args.dataset, args.out, args.seed, not args.no_progress)
        elif args.algo == "dagger":
            metrics = _dagger(args, cfg)
            metrics = {k: v for k, v in metrics.items() if k != "history"}
        else:
            from ..train.rl import run_rl

            metrics = run_rl(args.algo, args.env, cfg, args.out, seed=args.seed, resume=args.resume,
                             init_from=args.init_from, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"\ninterrupted: rerun with --resume to continue from what {args.out} holds",
              file=sys.stderr)
        return 130
    print(json.dumps(metrics, indent=2))
    print(f"model: {args.out}/model.zip\nevaluate: {_evaluate_hint(args)}")
    return 0


def _evaluate_hint(args: argparse.Namespace) -> str:
    """The ``epsilon-gym evaluate`` command for the new model (with its action type)."""
    from pathlib import Path

    from ..agents.sb3_agent import read_sidecar

    model = Path(args.out) / "model.zip"
    action = (read_sidecar(model).get("env_config") or {}).get("action")
    extra = ""
    if action and action.get("type") != "semantic":
        extra = f" --env-config '{json.dumps({'action': action})}'"
    return f"epsilon-gym evaluate --agent sb3:{model} --env {args.env} --seeds 1000-1049{extra}"


def _dagger(args: argparse.Namespace, cfg: dict) -> dict:
    from pathlib import Path

    from ..train.common import write_yaml
    from ..train.dagger import run_dagger
    from ..train.rl import RESUME_MAY_CHANGE, as_yaml_reads, check_resume_config, check_vec_kind

    check_vec_kind(cfg.get("vec_env", "native"))
    demos, summary = None, None
    if args.dataset:
        from ..train.bc import prepare_dataset

        demos, env_config, obs_space, act_space, summary = prepare_dataset(
            args.dataset, args.env, cfg.get("env_config"))
    else:
        from ..train.common import env_spaces

        if int(cfg.get("initial_episodes", 0)) > 0:
            raise ValueError("dagger with initial_episodes > 0 needs --dataset DIR "
                             "(or set initial_episodes: 0 in --hyperparams)")
        env_config = dict(cfg.get("env_config") or {})
        obs_space, act_space = env_spaces(args.env, env_config)
    cfg = {**cfg, "env_config": env_config}
    run_config = as_yaml_reads({"algo": "dagger", "env_id": args.env, "seed": args.seed,
                                "dataset": args.dataset, "dataset_summary": summary, **cfg})
    held = (Path(args.out) / "dagger" / "history.json").is_file()
    if held and not args.resume:
        raise ValueError(f"{args.out} already holds a DAgger run; use --resume or another --out")
    if held and (Path(args.out) / "config.yml").is_file():
        check_resume_config(Path(args.out) / "config.yml", run_config,
                            (*RESUME_MAY_CHANGE, "rounds"))
    write_yaml(f"{args.out}/config.yml", run_config)
    return run_dagger(args.env, cfg, args.out, demos, obs_space, act_space, seed=args.seed,
                      resume=args.resume, progress=not args.no_progress)
