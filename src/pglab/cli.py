"""``pglab``: the command line of the workbench (every command has --help).

    pglab exact     --env short_corridor --theta 0 0.5      exact J and grad J
    pglab estimate  --env short_corridor --estimator reinforce_baseline --episodes 100
    pglab estimators                                         list the estimators
    pglab validate  [params.yaml]                            check params before a run
    pglab plan      --profile paper --workers 2 16 128       units and wall time per stage on N workers
    pglab go gtp    --agent sl --checkpoint sl.pt            any Go agent as a GTP engine
"""

from __future__ import annotations

import argparse
import json
import sys


def _env_kwargs(pairs: list[str]) -> dict:
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep:
            raise SystemExit(f"error: --set expects KEY=VALUE, got {pair!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def _mdp_and_theta(args):
    import dataclasses

    import torch

    from pglab.mdp import library

    try:
        mdp = library.make(args.env, **_env_kwargs(args.set))
    except (KeyError, TypeError, ValueError) as e:
        raise SystemExit(f"error: {e}") from None
    if args.horizon is not None:
        mdp = mdp.with_horizon(args.horizon) if hasattr(mdp, "with_horizon") else dataclasses.replace(mdp, horizon=args.horizon)
    if args.theta is None:
        theta = torch.zeros(mdp.n_features, dtype=torch.float64)
    else:
        theta = torch.tensor(args.theta, dtype=torch.float64)
        if theta.shape != (mdp.n_features,):
            raise SystemExit(f"error: --theta needs {mdp.n_features} numbers for {mdp.name}, got {theta.numel()}")
    return mdp, theta


def cmd_exact(args) -> int:
    from pglab.mdp import exact

    mdp, theta = _mdp_and_theta(args)
    out = {
        "env": mdp.name,
        "horizon": mdp.horizon,
        "J": float(exact.J(mdp, theta)),
        "grad_J": exact.grad_pgt(mdp, theta).tolist(),
        "natural_gradient": exact.natural_gradient(mdp, theta).tolist(),
    }
    print(json.dumps(out, indent=2))
    return 0


def cmd_estimate(args) -> int:
    import torch

    from pglab.estimators import estimate
    from pglab.mdp import exact

    torch.set_num_threads(1)
    mdp, theta = _mdp_and_theta(args)
    if mdp.horizon is None:
        raise SystemExit(f"error: {mdp.name} has no horizon; pass --horizon T")
    try:
        est = estimate(mdp, theta, args.estimator, episodes=args.episodes, repetitions=args.repetitions, seed=args.seed)
    except KeyError as e:
        raise SystemExit(f"error: {e.args[0]}") from None
    except ValueError as e:  # e.g. an actor-critic estimator on the LQR
        raise SystemExit(f"error: {e}") from None
    g = exact.grad_pgt(mdp, theta) if hasattr(mdp, "phi") else mdp.grad(theta)
    mean = est.g.mean(0)
    out = {
        "env": mdp.name,
        "estimator": args.estimator,
        "episodes": est.episodes,
        "repetitions": est.g.shape[0],
        "estimate_mean": mean.tolist(),
        "exact_grad": g.tolist(),
        "cosine_of_mean": float(mean @ g / (mean.norm() * g.norm()).clamp_min(1e-300)),
        "mse": float(((est.g - g) ** 2).sum(-1).mean()),
        "env_steps_per_estimate": float(est.env_steps.double().mean()),
        "seconds": round(est.seconds, 3),
    }
    print(json.dumps(out, indent=2))
    return 0


def cmd_estimators(args) -> int:
    from pglab.estimators import ESTIMATORS

    for name, info in ESTIMATORS.items():
        print(f"{name:28s} {info.family:18s} {'unbiased' if info.unbiased else 'biased  '}  {info.summary}")
    return 0


def cmd_validate(args) -> int:
    from pglab.config import ParamsError, load_params

    try:
        params = load_params(args.params)
    except ParamsError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{args.params}: valid (profile {params['profile']}, stages: {', '.join(k for k in params if isinstance(params[k], dict))})")
    return 0


def cmd_plan(args) -> int:
    from pathlib import Path

    from pglab.config import ParamsError
    from pglab.plan import format_plan, plan

    if any(n < 1 for n in args.workers):
        print("error: --workers takes integers >= 1", file=sys.stderr)
        return 2
    params_file = Path(args.params)
    try:
        plans = plan(params_file, args.profile, params_file.resolve().parent)
    except ParamsError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    import yaml

    profile = args.profile or (yaml.safe_load(params_file.read_text()) or {}).get("profile", "default")
    print(format_plan(plans, args.workers, profile))
    return 0


def _add_env_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env", required=True, help="a built-in MDP: short_corridor, aliased_gridworld, garnet")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="builder arguments, e.g. n_features=16")
    p.add_argument("--horizon", type=int, default=None, help="episode horizon T (overrides the builder's)")
    p.add_argument("--theta", type=float, nargs="+", default=None, help="policy parameters (default: zeros)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pglab", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("exact", help="exact J, grad J and natural gradient of a log-linear policy")
    _add_env_args(p)
    p.set_defaults(fn=cmd_exact)

    p = sub.add_parser("estimate", help="estimate grad J with a named estimator and compare with the exact one")
    _add_env_args(p)
    p.add_argument("--estimator", required=True, help="an estimator name (see `pglab estimators`)")
    p.add_argument("--episodes", type=int, default=100, help="episodes per estimate (default 100)")
    p.add_argument("--repetitions", type=int, default=1, help="independent estimates (default 1)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(fn=cmd_estimate)

    p = sub.add_parser("estimators", help="list the gradient estimators")
    p.set_defaults(fn=cmd_estimators)

    p = sub.add_parser("validate", help="validate params.yaml (with its profile) before a run")
    p.add_argument("params", nargs="?", default="params.yaml")
    p.set_defaults(fn=cmd_validate)

    p = sub.add_parser("plan", help="units per stage and the estimated wall time on N workers (from measured costs)")
    p.add_argument("--params", default="params.yaml", help="params file (default: params.yaml)")
    p.add_argument("--profile", default=None, choices=["default", "tiny", "paper"],
                   help="size this profile (default: the one params.yaml selects)")
    p.add_argument("--workers", type=int, nargs="+", default=[2, 16, 128], metavar="N",
                   help="worker counts to estimate for (default: 2 16 128)")
    p.set_defaults(fn=cmd_plan)

    p = sub.add_parser("go", help="the AlphaGo phases on 9x9: `pglab go gtp --help`")
    go = p.add_subparsers(dest="go_command", required=True)
    # the names of pglab.go.agents.AGENT_KINDS, spelled out: importing it would load torch for every command
    go.add_parser("gtp", help="serve an agent (random, rollout, sl, mcts) as a GTP engine on stdin/stdout "
                  "(see `pglab go gtp --help`)")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:2] == ["go", "gtp"]:
        # The GTP engine owns its options (argparse cannot forward "--flags" through a subparser).
        from pglab.go import gtp_engine

        return gtp_engine.main(argv[2:])
    args = build_parser().parse_args(argv)
    return args.fn(args)


if __name__ == "__main__":
    sys.exit(main())
