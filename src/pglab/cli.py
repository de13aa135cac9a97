"""pglab: the command line of the workbench (every command has --help).

    pglab exact     --env short_corridor --theta 0 0.5      exact J and grad J
    pglab estimate  --env short_corridor --estimator reinforce_baseline --episodes 100
    pglab estimators                                         list the estimators
    pglab validate  [params.yaml]                            check params before a run
    pglab plan      --profile paper --workers 2 16 128       units and wall time per stage on N workers
    pglab go gtp    --agent sl --checkpoint sl.pt            any Go agent as a GTP engine

A bad argument or a damaged file is answered with one line "error: ..." (exit 1 or 2).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys

from pglab.errors import UserError, one_line

ENVS = ("short_corridor", "aliased_gridworld", "garnet", "lqr")
"""The names of pglab.mdp.library.MDPS, spelled out: importing it would load torch for every command."""


class Parser(argparse.ArgumentParser):
    """argparse with a bad argument answered in one line, ``error: <prog>: <what>``, exit 2."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # argparse takes "-1e3" for an option (it knows only -1 and -1.5 as numbers): --theta 1 -1e3
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

    def error(self, message: str):
        self.exit(2, f"error: {self.prog}: {message} (see {self.prog} --help)\n")


def _json_value(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def _env_kwargs(pairs: list[str]) -> dict:
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise UserError(f"--set expects KEY=VALUE, got {pair!r}")
        out[key] = _json_value(value)
    return out


def _check_builder_args(env: str, builder, kwargs: dict) -> None:
    """Each ``--set`` key must be an argument of the env's builder, of the type of its default.

    Sizes (every int argument but ``seed``) must be >= 1 and floats finite:
    the builders would otherwise fail deep in torch, or build an empty MDP.
    """
    import inspect

    params = inspect.signature(builder).parameters
    for key, value in kwargs.items():
        if key not in params:
            raise UserError(f"--set {key}: {env} has no argument {key!r}; its arguments: {', '.join(params)}")
        default = params[key].default
        if key == "horizon" and value is None and "None" in str(params[key].annotation):
            continue  # no time limit (the builder checks that episodes still end)
        if key == "horizon" or isinstance(default, int) and not isinstance(default, bool):
            if not isinstance(value, int) or isinstance(value, bool):
                raise UserError(f"--set {key}: {env} needs an integer, got {value!r}")
            if key != "seed" and value < 1:
                raise UserError(f"--set {key}: {env} needs {key} >= 1, got {value}")
        elif isinstance(default, float):
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise UserError(f"--set {key}: {env} needs a finite number, got {value!r}")


def _with_horizon(mdp, horizon: int):
    import dataclasses

    if horizon < 1:
        raise UserError(f"--horizon must be >= 1, got {horizon}")
    return mdp.with_horizon(horizon) if hasattr(mdp, "with_horizon") else dataclasses.replace(mdp, horizon=horizon)


def _mdp_and_theta(args):
    import torch

    from pglab.mdp import library

    if args.env not in library.MDPS:
        raise UserError(f"--env: unknown MDP {args.env!r}; known: {', '.join(library.MDPS)}")
    kwargs = _env_kwargs(args.set)
    _check_builder_args(args.env, library.MDPS[args.env], kwargs)
    try:
        mdp = library.make(args.env, **kwargs)
        if args.horizon is not None:
            mdp = _with_horizon(mdp, args.horizon)
    except UserError:
        raise
    except (TypeError, ValueError, RuntimeError, MemoryError) as e:  # the builder's own checks, or no memory
        raise UserError(f"--env {args.env}: {one_line(e)}") from None
    if args.theta is None:
        theta = torch.zeros(mdp.n_features, dtype=torch.float64)
    else:
        if not all(math.isfinite(v) for v in args.theta):
            raise UserError(f"--theta must be finite numbers, got {' '.join(map(str, args.theta))}")
        theta = torch.tensor(args.theta, dtype=torch.float64)
        if theta.shape != (mdp.n_features,):
            raise UserError(f"--theta needs {mdp.n_features} numbers for {mdp.name}, got {theta.numel()}")
    return mdp, theta


def lqr_fisher(mdp, theta):
    """The Fisher matrix of u ~ N(-K x, sigma^2 I) over the horizon, weighted like grad J.

    With eps = u + K x ~ N(0, sigma^2 I) independent of x, the score is
    d log pi / d K_ij = -eps_i x_j / sigma^2, so
    E[psi_ij psi_kl] = delta_ik E[x_j x_l] / sigma^2 and, for theta = vec K
    (row-major), F = sum_t gamma^t (I_m kron S_t) / sigma^2 with the state
    second moments S_{t+1} = (A - BK) S_t (A - BK)^T + sigma^2 B B^T, S_0 = Sigma_0
    (the recursion of pglab.mdp.lqr.J).
    """
    import torch

    K = mdp.gain(theta)
    closed = mdp.A - mdp.B @ K
    noise = mdp.sigma**2 * mdp.B @ mdp.B.T
    S, total = mdp.Sigma0, torch.zeros_like(mdp.Sigma0)
    for t in range(mdp.horizon):
        total = total + mdp.gamma**t * S
        S = closed @ S @ closed.T + noise
    return torch.kron(torch.eye(mdp.m, dtype=total.dtype), total) / mdp.sigma**2


def _exact_lqr(mdp, theta) -> dict:
    """J, grad J and the natural gradient of the LQR's Gaussian policy (pglab.mdp.lqr), theta = vec K."""
    import torch

    from pglab.mdp import lqr

    value = float(lqr.J(mdp, mdp.gain(theta)))
    if not math.isfinite(value):
        raise UserError(
            f"{mdp.name}: J overflows at this --theta (the gain K = theta makes the state explode)",
            fix="pass a smaller --theta",
        )
    grad = mdp.grad(theta)
    natural = None  # sigma = 0: a deterministic policy has no Fisher matrix
    if mdp.sigma > 0:
        natural = (torch.linalg.pinv(lqr_fisher(mdp, theta), hermitian=True) @ grad).tolist()
    return {"J": value, "grad_J": grad.tolist(), "natural_gradient": natural}


def cmd_exact(args) -> int:
    import torch

    from pglab.mdp import exact

    mdp, theta = _mdp_and_theta(args)
    try:
        if hasattr(mdp, "phi"):
            values = {
                "J": float(exact.J(mdp, theta)),
                "grad_J": exact.grad_pgt(mdp, theta).tolist(),
                "natural_gradient": exact.natural_gradient(mdp, theta).tolist(),
            }
        else:
            values = _exact_lqr(mdp, theta)
    except torch.linalg.LinAlgError:
        # without a horizon, I - gamma P_pi is singular when pi (almost) never reaches a terminal state
        raise UserError(
            f"{mdp.name}: no finite J at this --theta (the policy never ends an episode)",
            fix="pass another --theta, or --horizon T",
        ) from None
    print(json.dumps({"env": mdp.name, "horizon": mdp.horizon, **values}, indent=2))
    return 0


def cmd_estimate(args) -> int:
    import torch

    from pglab.estimators import ESTIMATORS, estimate
    from pglab.mdp import exact

    torch.set_num_threads(1)
    if args.estimator not in ESTIMATORS:
        raise UserError(
            f"--estimator: unknown estimator {args.estimator!r}; known: {', '.join(ESTIMATORS)} (see pglab estimators)"
        )
    mdp, theta = _mdp_and_theta(args)
    if mdp.horizon is None:
        raise UserError(f"{mdp.name} has no horizon; pass --horizon T")
    try:
        est = estimate(mdp, theta, args.estimator, episodes=args.episodes, repetitions=args.repetitions, seed=args.seed)
    except KeyError as e:
        raise UserError(str(e.args[0])) from None
    except ValueError as e:  # e.g. an actor-critic estimator on the LQR
        raise UserError(f"--estimator {args.estimator} on {mdp.name}: {one_line(e)}") from None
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
        print(f"error: {one_line(e, 1000)}", file=sys.stderr)
        return 2
    print(
        f"{args.params}: valid (profile {params['profile']}, stages: {', '.join(k for k in params if isinstance(params[k], dict))})"
    )
    return 0


def cmd_schema(args) -> int:
    from pglab.config.schema_json import main

    return main()


def cmd_plan(args) -> int:
    from pathlib import Path

    from pglab.config import ParamsError, load_params
    from pglab.plan import format_plan, plan

    if any(n < 1 for n in args.workers):
        print("error: --workers takes integers >= 1", file=sys.stderr)
        return 2
    params_file = Path(args.params)
    try:
        plans = plan(params_file, args.profile, params_file.resolve().parent)
        profile = args.profile or load_params(params_file)["profile"]
    except ParamsError as e:
        print(f"error: {one_line(e, 1000)}", file=sys.stderr)
        return 2
    print(format_plan(plans, args.workers, profile))
    return 0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def _add_env_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env", required=True, help=f"a built-in MDP: {', '.join(ENVS)}")
    p.add_argument(
        "--set",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="builder arguments, e.g. n_features=16 (garnet) or sigma=0.2 (lqr)",
    )
    p.add_argument("--horizon", type=int, default=None, help="episode horizon T (overrides the builder's)")
    p.add_argument(
        "--theta",
        type=float,
        nargs="+",
        default=None,
        help="policy parameters (default: zeros; for the LQR theta = vec K, row-major)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="pglab", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("exact", help="exact J, grad J and natural gradient of the env's policy")
    _add_env_args(p)
    p.set_defaults(fn=cmd_exact)

    p = sub.add_parser("estimate", help="estimate grad J with a named estimator and compare with the exact one")
    _add_env_args(p)
    p.add_argument("--estimator", required=True, help="an estimator name (see `pglab estimators`)")
    p.add_argument("--episodes", type=_positive_int, default=100, help="episodes per estimate (default 100)")
    p.add_argument("--repetitions", type=_positive_int, default=1, help="independent estimates (default 1)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(fn=cmd_estimate)

    p = sub.add_parser("estimators", help="list the gradient estimators")
    p.set_defaults(fn=cmd_estimators)

    p = sub.add_parser("validate", help="validate params.yaml (with its profile) before a run")
    p.add_argument("params", nargs="?", default="params.yaml")
    p.set_defaults(fn=cmd_validate)

    p = sub.add_parser("schema", help="print params.yaml's JSON schema (pglab schema > docs/params.schema.json)")
    p.set_defaults(fn=cmd_schema)

    p = sub.add_parser("plan", help="units per stage and the estimated wall time on N workers (from measured costs)")
    p.add_argument("--params", default="params.yaml", help="params file (default: params.yaml)")
    p.add_argument(
        "--profile",
        default=None,
        choices=["default", "tiny", "paper"],
        help="size this profile (default: the one params.yaml selects)",
    )
    p.add_argument(
        "--workers",
        type=int,
        nargs="+",
        default=[2, 16, 128],
        metavar="N",
        help="worker counts to estimate for (default: 2 16 128)",
    )
    p.set_defaults(fn=cmd_plan)

    p = sub.add_parser("go", help="the AlphaGo phases on 9x9: `pglab go gtp --help`")
    go = p.add_subparsers(dest="go_command", metavar="{gtp}", required=True)
    # the names of pglab.go.play.agents.AGENT_KINDS, spelled out: importing it would load torch for every command
    go.add_parser(
        "gtp",
        help="serve an agent (random, rollout, sl, mcts) as a GTP engine on stdin/stdout (see `pglab go gtp --help`)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:2] == ["go", "gtp"]:
        # The GTP engine owns its options (argparse cannot forward "--flags" through a subparser).
        from pglab.go.play import gtp_engine

        return gtp_engine.main(argv[2:])
    args = build_parser().parse_args(argv)
    try:
        return args.fn(args)
    except UserError as e:  # a bad argument or a damaged file: one line, never a traceback
        print(f"error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
