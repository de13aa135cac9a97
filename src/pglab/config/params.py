"""The models of params.yaml: one per section (one per DVC stage), each field declared once, checked before any work.

Sections a library config covers are that config (``go_eval.mcts`` is ``MCTSConfig``) or its
params part (``go_sl.sl`` is ``SLParams``, of which ``SLConfig`` adds the seed); the others are
declared here.  Names that plugins may add are looked up, never listed: estimators through
``pglab.estimators.registry.get``, MDP builders through ``pglab.mdp.library.get_builder``, and a
gradient-study env's builder arguments against the builder's signature (:meth:`EnvEntry._builder_args`).

Adding a key: one field line in its model, ``name: Annotated[type, Int(ge=1)] = Field(description=...)``
(no default: params.yaml must give it), its value and comment in params.yaml, and the stage's
``params:`` in dvc.yaml if a stage reads it (CONTRIBUTING.md, "Add a parameter").
"""

from __future__ import annotations

import inspect
from typing import Annotated, Any, ClassVar, Literal

from pydantic import AfterValidator, Discriminator, Field, Tag, ValidationError, field_validator, model_validator

from pglab.deep import names as deep_names
from pglab.estimators import names as estimator_names
from pglab.fields import (
    PARAMS_FILE,
    Bool,
    Choice,
    Float,
    Int,
    ParamsError,
    ParamsModel,
    Registered,
    Str,
    Unique,
    checked,
    fail,
    params_error,
)
from pglab.gait.evaluate import EvalSettings
from pglab.gait.search import METHODS as GAIT_METHODS
from pglab.gait.search import SearchConfig, SearchSettings
from pglab.go.models.rollout_numpy import RolloutParams
from pglab.go.play.pachi import PACHI_MIN_PLAYOUTS
from pglab.go.search.mcts import MCTSConfig
from pglab.go.training.rl_params import EvenGames, RLParams
from pglab.go.training.sl import MAX_BOARD, MIN_BOARD, SLParams
from pglab.go.training.value_fit import ValueParams
from pglab.learning.pendulum import METHODS as PENDULUM_METHODS
from pglab.mdp import library

PROFILES = ("default", "tiny", "paper")

# Shared field types.
Number = Annotated[float, Float()]
Positive = Annotated[float, Float(gt=0.0)]
Probability = Annotated[float, Float(ge=0.0, le=1.0)]
Count = Annotated[int, Int(ge=1)]
Level = Annotated[int, Int(ge=0, le=10)]
"""A GNU Go level."""
EstimatorName = Annotated[str, Registered(estimator_names.lookup, "registered estimators")]
EstimatorNames = Annotated[list[EstimatorName], Field(min_length=1), Unique()]
Budgets = Annotated[list[Count], Field(min_length=1), Unique()]
MDPName = Annotated[str, Registered(library.get_builder, "registered MDPs")]


def _pair(message: str):
    """A [lo, hi] list: exactly two entries, lo <= hi (else ``message``)."""

    def check(values: list) -> list:
        if len(values) != 2 or values[0] > values[1]:
            raise fail(message, values)
        return values

    return AfterValidator(check)


# --- gradient_study -------------------------------------------------------------------------------------------


class ThetaDraw(ParamsModel):
    """theta ~ scale * N(0, I) from a seeded generator."""

    seed: Annotated[int, Int(ge=0)] = Field(description="seed of theta's draw")
    scale: Annotated[float, Float(ge=0.0)] = Field(description="theta's standard deviation")


def _theta_shape(value: Any) -> str | None:
    if isinstance(value, list):
        return "~list"
    return "~draw" if isinstance(value, (dict, ThetaDraw)) else None


Theta = Annotated[
    Annotated[Annotated[list[Number], Field(min_length=1)], Tag("~list")] | Annotated[ThetaDraw, Tag("~draw")],
    Discriminator(
        _theta_shape,
        custom_error_type="params",
        custom_error_message="must be a list of numbers or a mapping {seed, scale}",
    ),
]
"""A theta given as a list, or drawn ({seed, scale}); the tags (``~``) never appear in an error's key."""

ENV_KEYS = ("mdp", "theta", "estimators", "budgets")

_BUILDER_ARGS: dict[str, Any] = {
    "horizon": Count,
    "gamma": Annotated[float, Float(gt=0.0, le=1.0)],
    "sigma": Positive,
    "seed": Annotated[int, Int(ge=0)],
}
"""The builder arguments with a range of their own; other int arguments are counts >= 1, the rest numbers."""


class EnvEntry(ParamsModel):
    """A gradient-study env: its MDP, the builder's arguments (any the builder takes) and theta."""

    model_config = {"extra": "allow"}

    mdp: MDPName = Field(description="the MDP builder (default: the env's label)")
    theta: Theta = Field(description="the theta at which the gradient is measured: a list, or {seed, scale}")
    estimators: EstimatorNames | None = Field(None, description="this env's own estimators instead of the section's")
    budgets: Budgets | None = Field(None, description="this env's own budgets instead of the section's")
    params_optional: ClassVar[frozenset[str]] = frozenset({"mdp", "estimators", "budgets"})

    @model_validator(mode="after")
    def _builder_args(self) -> EnvEntry:
        """The other keys against the builder's signature; then the MDP is built (cheap) to check theta."""
        builder = library.get_builder(self.mdp)
        signature = inspect.signature(builder).parameters
        extra = self.__pydantic_extra__ or {}
        for key, value in extra.items():
            if key not in signature:
                known = ", ".join([*ENV_KEYS, *signature])
                raise fail(f"unknown key for {self.mdp}; known keys: {known}", value, at=key)
            default = signature[key].default
            if isinstance(default, str) or signature[key].annotation in (str, "str"):
                kind: Any = str  # e.g. the path of an mdp: file
            else:
                kind = _BUILDER_ARGS.get(key, Count if isinstance(default, int) else Number)
            extra[key] = checked(kind, value, at=key)
        for key, parameter in signature.items():
            if parameter.default is inspect.Parameter.empty and key not in extra:
                raise fail(f"missing (required by {self.mdp})", at=key)
        # Building the MDP is cheap: errors only its builder can see (garnet's branching > n_states, a bad
        # array of an mdp: file, ...) and theta's length are caught here, before any work.
        try:
            mdp = builder(**extra)
        except ValueError as e:
            raise fail(str(e)) from None
        if getattr(mdp, "horizon", None) is None:
            raise fail("missing (required): sampling needs a finite horizon", at="horizon")
        if isinstance(self.theta, list) and len(self.theta) != mdp.n_features:
            raise fail(f"must have {mdp.n_features} entries for {self.mdp}", self.theta, at="theta")
        return self


class GAESweep(ParamsModel):
    """``gradient_study.gae``: ac_gae's lambda in the grid and the sweep over lambda (docs/DESIGN.md, "GAE(λ)")."""

    lam: Probability = Field(description="ac_gae's lambda in the estimator grid (Schulman et al. 2016: 0.9-0.99)")
    lambdas: Annotated[list[Probability], Field(min_length=2), Unique()] = Field(
        description="the sweep: every lambda on the same episodes per (env, budget)"
    )
    envs: Annotated[list[str], Unique()] = Field(description="labels of tabular envs of gradient_study.envs")
    budgets: Budgets = Field(description="episodes per estimate in the sweep; K = repetitions estimates per lambda")


class ExactGarnets(ParamsModel):
    """``gradient_study.exact_garnets``: the exact baseline ratios over seeded random garnets (docs/DESIGN.md)."""

    count: Annotated[int, Int(ge=1)] = Field(description="garnets per d, seeded 0 .. count - 1")
    dims: Annotated[list[Count], Field(min_length=1), Unique()] = Field(description="feature dimensions d swept")
    theta_scale: Annotated[float, Float(ge=0.0)] = Field(description="theta ~ scale * N(0, I) from each garnet's seed")


class GradientStudy(ParamsModel):
    """Stage gradient_study: every estimator x budget x env, K independent estimates each."""

    envs: Annotated[dict[str, EnvEntry], Field(min_length=1)] = Field(
        description="label -> env: mdp (default: the label), the builder's arguments, theta, and optionally its "
        "own estimators / budgets"
    )
    estimators: EstimatorNames = Field(description="registry estimators run on every env they apply to")
    budgets: Budgets = Field(description="episodes per estimate")
    repetitions: Annotated[int, Int(ge=10)] = Field(description="K independent estimates per budget")
    bootstrap: Annotated[int, Int(ge=100)] = Field(description="bootstrap resamples for every CI")
    gae: GAESweep | None = Field(None, description="GAE(lambda): ac_gae's lambda and the sweep over lambda")
    exact_garnets: ExactGarnets | None = Field(
        None, description="the garnet sweep of exact baseline variance ratios (none: no sweep)"
    )
    params_optional: ClassVar[frozenset[str]] = frozenset({"gae", "exact_garnets"})

    @model_validator(mode="after")
    def _gae_envs_are_tabular_envs(self) -> GradientStudy:
        tabular = [label for label, env in self.envs.items() if env.mdp != "lqr"]
        for i, label in enumerate(self.gae.envs if self.gae else []):
            if label not in tabular:
                raise fail(
                    f"must be a tabular env of gradient_study.envs ({', '.join(tabular)})", label, at=f"gae.envs[{i}]"
                )
        return self

    @field_validator("envs", mode="before")
    @classmethod
    def _label_is_the_default_mdp(cls, envs: Any) -> Any:
        if not isinstance(envs, dict):
            return envs
        return {label: {"mdp": label, **env} if isinstance(env, dict) else env for label, env in envs.items()}


# --- learning -------------------------------------------------------------------------------------------------


class CurveEnv(ParamsModel):
    """One env of the learning curves: theta <- theta + alpha g_hat from theta0."""

    mdp: Annotated[str, Choice("short_corridor", "aliased_gridworld")] = Field(description="the tabular MDP")
    horizon: Count = Field(description="episode length T")
    theta0: Annotated[list[Number], Field(min_length=1)] | None = Field(
        None, description="the start theta (default: 0); one entry per feature"
    )
    alpha: Positive = Field(description="step size")
    alpha_overrides: dict[EstimatorName, Positive] | None = Field(None, description="estimator -> its own step size")
    max_step_norm: Positive | None = Field(None, description="a longer step is shortened to this norm")
    params_optional: ClassVar[frozenset[str]] = frozenset({"theta0", "alpha_overrides", "max_step_norm"})

    @model_validator(mode="after")
    def _theta0_fits(self) -> CurveEnv:
        mdp = library.get_builder(self.mdp)(horizon=self.horizon)
        if self.theta0 is not None and len(self.theta0) != mdp.n_features:
            raise fail(f"must have {mdp.n_features} entries for {self.mdp}", self.theta0, at="theta0")
        return self


class Curves(ParamsModel):
    envs: Annotated[dict[str, CurveEnv], Field(min_length=1)] = Field(description="label -> env")
    estimators: EstimatorNames = Field(description="registry estimators, one learner per seed each")
    episodes: Count = Field(description="per update (finite differences: rollouts per J estimate)")
    updates: Count = Field(description="updates per learner")
    seeds: Annotated[int, Int(ge=2)] = Field(description="learners per estimator and env")
    bootstrap: Annotated[int, Int(ge=100)] = Field(description="stratified bootstrap resamples of the aggregate IQM")


class Baseline(ParamsModel):
    alpha_theta: Positive = Field(description="step size of theta")
    alpha_w: Positive = Field(description="step size of the baseline's weights")


class SuttonBarto(ParamsModel):
    """S&B Figs. 13.1 and 13.2: per-step REINFORCE (+ baseline) on the short corridor, untruncated, gamma = 1."""

    runs: Annotated[int, Int(ge=2)] = Field(description="runs per step size (the book: 100)")
    episodes: Count = Field(description="episodes per run")
    alphas: Annotated[list[Positive], Field(min_length=1), Unique()] = Field(description="REINFORCE step sizes")
    baseline: Baseline = Field(description="REINFORCE with baseline's step sizes")
    theta0: Annotated[list[Number], Field(min_length=2)] = Field(description="the start theta (2 entries)")
    min_prob: Annotated[float, Float(ge=0.0, le=0.49)] = Field(
        description="each action probability is floored at this (the book's companion code: 0.05)"
    )
    final_window: Count = Field(description="'final' = mean return of the last this many episodes")

    @model_validator(mode="after")
    def _fits(self) -> SuttonBarto:
        if len(self.theta0) != 2:
            raise fail("must have 2 entries for short_corridor", self.theta0, at="theta0")
        if self.final_window > self.episodes:
            raise fail(f"must be <= episodes ({self.episodes})", self.final_window, at="final_window")
        return self


class Softmax(ParamsModel):
    alpha: Positive = Field(description="step size of theta (theta0 = 0)")
    alpha_w: Annotated[float, Float(ge=0.0)] = Field(description="step size of the baseline")
    episodes: Count = Field(description="episodes per run")


class QLearning(ParamsModel):
    alpha: Annotated[float, Float(gt=0.0, le=1.0)] = Field(description="step size")
    epsilon: Probability = Field(description="epsilon-greedy exploration")
    episodes: Count = Field(description="episodes per run")


class Aliased(ParamsModel):
    """The aliased gridworld: a stochastic softmax policy vs epsilon-greedy Q-learning."""

    horizon: Count = Field(description="success = gold within this many steps")
    runs: Annotated[int, Int(ge=2)] = Field(description="runs per learner")
    softmax: Softmax = Field(description="S&B REINFORCE with baseline")
    q_learning: QLearning = Field(description="tabular Q-learning on the aliased observations")


def _p0(values: list) -> list:
    if len(values) != 2 or max(values) >= 1.0:
        raise fail("must be [Pr_row[Heads], Pr_col[Heads]]", values)
    return values


class Pennies(ParamsModel):
    """Matching pennies: gradient ascent of both players."""

    p0: Annotated[list[Annotated[float, Float(gt=0.0, le=1.0)]], Field(min_length=2), AfterValidator(_p0)] = Field(
        description="Pr[Heads] of the row and the column player at the start"
    )
    eta: Positive = Field(description="step size")
    iterations: Annotated[int, Int(ge=10)] = Field(description="gradient steps")
    runs: Annotated[int, Int(ge=2)] = Field(description="sampled-gradient runs")
    games: Count = Field(description="plays per sampled gradient")
    epsilon_greedy: list[Probability] = Field(description="epsilon of the epsilon-greedy comparison policies")
    near_deterministic: list[Probability] = Field(description="Pr[Heads] of the near-deterministic policies")


class PendulumCritic(ParamsModel):
    """``learning.pendulum.critic``: GAE(lambda) advantages from an MLP critic.

    docs/DESIGN.md, "Learning experiments".
    """

    lmbda: Probability = Field(description="GAE's lambda (TorchRL's name): A_t = sum_l (gamma lambda)^l delta_{t+l}")
    width: Count = Field(description="hidden units in each of the critic MLP's two tanh layers")
    lr: Positive = Field(description="the critic's Adam step size")
    epochs: Count = Field(description="full-batch critic steps per update, towards GAE's value targets")


class Pendulum(ParamsModel):
    """InvertedPendulum-v5 (TorchRL GymEnv), u ~ N(-K x, sigma^2) from K = 0."""

    methods: Annotated[list[Annotated[str, Choice(*PENDULUM_METHODS)]], Field(min_length=1), Unique()] = Field(
        description="pglab.learning.pendulum.METHODS to run"
    )
    seeds: Count = Field(description="runs per method")
    iterations: Count = Field(description="upper bound of the updates; max_env_steps ends the run first")
    episodes: Count = Field(description="per update, stepped as one batched env")
    max_env_steps: Count = Field(description="env steps per run")
    sigma: Positive = Field(description="the policy's standard deviation")
    lr: Positive = Field(description="Adam's step size on K")
    gamma: Annotated[float, Float(gt=0.0, le=1.0)] = Field(description="discount")
    final_episodes: Count = Field(description="mean-action episodes scoring the learned K")
    critic: PendulumCritic = Field(description="actor_critic_gae's GAE(lambda) and MLP critic V(x; w)")


class Learning(ParamsModel):
    """Stage learning (docs/DESIGN.md, "Learning experiments"): what the estimators do when they learn."""

    curves: Curves = Field(description="learning curves with every registry estimator; J(theta) exact")
    sutton_barto: SuttonBarto = Field(description="S&B Figs. 13.1 and 13.2")
    aliased: Aliased = Field(description="the aliased gridworld")
    pennies: Pennies = Field(description="matching pennies")
    pendulum: Pendulum = Field(description="InvertedPendulum-v5")


# --- gait -----------------------------------------------------------------------------------------------------


class GaitSearch(SearchSettings):
    """``gait.search``: the search settings and the perturbations' scale."""

    epsilon_scale: Positive = Field(
        description="multiplies the per-parameter epsilon_i (pglab.gait.gait.EPSILON, ~5% of each range)"
    )

    @model_validator(mode="after")
    def _scored(self) -> GaitSearch:
        if self.final_repeats < 1:  # the stage reports the learned gaits' speed
            raise fail("must be an integer >= 1", self.final_repeats, at="final_repeats")
        return self


class Filmstrip(ParamsModel):
    frames: Annotated[int, Int(ge=1, le=16)] = Field(description="frames per gait")
    width: Annotated[int, Int(ge=32, le=640)] = Field(description="frame width (px)")
    height: Annotated[int, Int(ge=32, le=480)] = Field(description="frame height (px)")


class Gait(ParamsModel):
    """Stage gait: Kohl & Stone (2004), lecture §9.5.1; every method gets the same traversal budget."""

    methods: Annotated[list[Annotated[str, Choice(*GAIT_METHODS)]], Field(min_length=1), Unique()] = Field(
        description="pglab.gait.search.METHODS to compare"
    )
    seeds: Count = Field(description="runs per method, seeded seed, seed+1, ...")
    evaluations: Count = Field(description="traversals per run")
    threads: Annotated[int, Int(ge=0)] = Field(
        description="rollout threads (0 = this worker's share of the CPUs; never changes a result)"
    )
    search: GaitSearch = Field(description="pglab.gait.search.SearchConfig's settings")
    evaluation: EvalSettings = Field(description="one traversal (unset keys keep EvalConfig's defaults)")
    filmstrip: Filmstrip = Field(description="start and best learned gait, noiseless, one cycle each")

    @model_validator(mode="after")
    def _budget_fits(self) -> Gait:
        config = SearchConfig(**self.search.model_dump(exclude={"epsilon_scale"}))
        for method in self.methods:
            if self.evaluations < config.cost(method):
                raise fail(
                    f"must be >= one {method} iteration ({config.cost(method)} traversals)",
                    self.evaluations,
                    at="evaluations",
                )
        return self


# --- deep_gradients -------------------------------------------------------------------------------------------


class DeepPPO(ParamsModel):
    """``deep_gradients.ppo``: the agent's settings (pglab.deep.train.PPOConfig; gamma 0.99, lambda 0.95 fixed)."""

    frames_per_batch: Count = Field(description="env steps per PPO batch (the agent's batch; CleanRL: 2048)")
    n_envs: Count = Field(description="envs the Collector steps together")
    epochs: Count = Field(description="passes over each batch")
    minibatch: Count = Field(description="pairs per minibatch")
    lr: Positive = Field(description="Adam's learning rate, annealed linearly to 0")
    clip_epsilon: Annotated[float, Float(gt=0.0, le=0.9)] = Field(description="PPO's clip range")
    critic_coeff: Positive = Field(description="weight of the critic's loss")
    max_grad_norm: Positive = Field(description="gradient clipping")

    @model_validator(mode="after")
    def _minibatch_fits(self) -> DeepPPO:
        if self.minibatch > self.frames_per_batch:
            raise fail(f"must be <= frames_per_batch ({self.frames_per_batch})", self.minibatch, at="minibatch")
        if self.frames_per_batch % self.n_envs:
            raise fail(f"must divide frames_per_batch ({self.frames_per_batch})", self.n_envs, at="n_envs")
        return self


class DeepCritic(ParamsModel):
    states: Annotated[int, Int(ge=2)] = Field(description="visited states at which V is checked")
    rollouts: Annotated[int, Int(ge=2)] = Field(description="Monte-Carlo rollouts from each saved state")
    horizon: Count = Field(description="steps per rollout at most (truncation error <= gamma^horizon max|V|)")


def _deep_estimator(name: str) -> str:
    if name in deep_names.BUILT_IN:
        return name
    from pglab.estimators import registry

    try:
        info = registry.get(name)
    except KeyError as e:
        raise fail(
            f"not a deep estimator ({', '.join(deep_names.BUILT_IN)}) nor a registered one: {e.args[0]}", name
        ) from None
    if deep_names.TASK_KIND not in info.tasks:
        raise fail(f"estimator {name!r} does not declare the task kind {deep_names.TASK_KIND!r} (tasks={info.tasks})")
    return name


def _mujoco_env(env_id: str) -> str:
    if env_id not in deep_names.TASK_IDS:
        raise fail(
            f"not one of the Gymnasium MuJoCo v5 tasks pglab re-states ({', '.join(deep_names.TASK_IDS)})", env_id
        )
    return env_id


class DeepGradients(ParamsModel):
    """Stage deep_gradients: gradient estimators of PPO's neural Gaussian policy against a high-sample reference."""

    envs: Annotated[list[Annotated[str, AfterValidator(_mujoco_env)]], Field(min_length=1), Unique()] = Field(
        description="Gymnasium MuJoCo v5 task ids (pglab.deep.tasks.TASKS)"
    )
    seeds: Count = Field(description="PPO runs per env (learning curves with CIs over them)")
    measured_seeds: Count = Field(description="runs whose checkpoints get gradients measured (the first ones)")
    train_steps: Count = Field(description="env steps per PPO run")
    checkpoints: Annotated[list[Annotated[int, Int(ge=0)]], Field(min_length=1), Unique()] = Field(
        description="env steps at which theta is saved and measured (0 = before training)"
    )
    reference_pairs: Count = Field(description="M: state-action pairs per checkpoint (both halves)")
    chunk_pairs: Count = Field(description="pairs per unit of work (whole episodes)")
    block_pairs: Count = Field(description="pairs per block, the resampling unit (whole episodes)")
    batch_sizes: Annotated[list[Count], Field(min_length=1), Unique()] = Field(
        description="B: pairs per estimate, from the agent's batch up"
    )
    estimators: Annotated[list[Annotated[str, AfterValidator(_deep_estimator)]], Field(min_length=1), Unique()] = Field(
        description="pglab.deep.gradients.BUILT_IN names or registry estimators with tasks=('mujoco',)"
    )
    slots: Count = Field(description="envs the sampler steps together")
    bootstrap: Annotated[int, Int(ge=100)] = Field(description="bootstrap resamples per CI")
    ppo: DeepPPO = Field(description="the agent: pglab.deep.train.PPOConfig's settings")
    critic: DeepCritic = Field(description="V against Monte-Carlo returns from saved MjData states")

    @model_validator(mode="after")
    def _consistent(self) -> DeepGradients:
        for i, steps in enumerate(self.checkpoints):
            if steps > self.train_steps:
                raise fail(
                    f"must be within the training budget [0, train_steps={self.train_steps}]",
                    steps,
                    at=f"checkpoints[{i}]",
                )
        if self.measured_seeds > self.seeds:
            raise fail(f"must be <= seeds ({self.seeds})", self.measured_seeds, at="measured_seeds")
        largest = max(self.batch_sizes)
        if self.chunk_pairs < largest:
            raise fail(
                f"must be >= the largest batch size ({largest}): a batch lies inside one chunk",
                self.chunk_pairs,
                at="chunk_pairs",
            )
        chunks = -(-self.reference_pairs // self.chunk_pairs)
        if chunks < 4:
            raise fail(
                f"must give >= 4 chunks of chunk_pairs={self.chunk_pairs} (two per half, for the split-half check "
                f"and two estimates per half at every batch size), i.e. >= {4 * self.chunk_pairs}",
                self.reference_pairs,
                at="reference_pairs",
            )
        if self.block_pairs > min(self.batch_sizes):
            raise fail(
                f"must be <= the smallest batch size ({min(self.batch_sizes)})", self.block_pairs, at="block_pairs"
            )
        return self


# --- go -------------------------------------------------------------------------------------------------------


class GoExpertData(ParamsModel):
    """Stage go_expert_data: GNU Go self-play games (AlphaGo phase 1's experts)."""

    n_games: Annotated[int, Int(ge=2)] = Field(description="games played")
    level: Level = Field(description="GNU Go level of both players")
    board_size: Annotated[int, Int(ge=MIN_BOARD, le=MAX_BOARD)] = Field(description="board side")
    komi: Annotated[float, Float(ge=-50.0, le=50.0)] = Field(description="komi")
    opening_moves: Annotated[
        list[Annotated[int, Int(ge=0, le=20)]],
        Field(min_length=2),
        _pair("must be [lo, hi] with 0 <= lo <= hi <= 20"),
    ] = Field(description="[lo, hi]: k ~ U{lo..hi} random legal moves off the first line")
    opening_in_tables: Annotated[bool, Bool()] = Field(
        True, description="tabulate the random opening moves as if they were expert moves"
    )
    test_fraction: Annotated[float, Float(gt=0.0, le=0.5)] = Field(description="share of games held out")
    params_optional: ClassVar[frozenset[str]] = frozenset({"opening_in_tables"})


class SLEvaluation(ParamsModel):
    games: Annotated[int, Int(ge=0)] = Field(description="per policy vs GNU Go, colors alternating; 0 skips the games")
    level: Level = Field(description="GNU Go level of the opponent")
    timing_states: Count = Field(description="random mid-game positions timed at batch 1")
    compiled_rollout: Annotated[bool, Bool()] = Field(
        True, description="p_pi on the compiled board (pglab.go.models.rollout_compiled) for games and timings"
    )
    params_optional: ClassVar[frozenset[str]] = frozenset({"compiled_rollout"})


class GoSL(ParamsModel):
    """Stage go_sl: p_sigma's training and the phase-1 measurements beside go_rollout's p_pi."""

    sl: SLParams = Field(description="pglab.go.training.sl.SLConfig without the seed")
    evaluation: SLEvaluation = Field(description="p_sigma and p_pi against GNU Go, and timed")

    @model_validator(mode="after")
    def _net_builds(self) -> GoSL:
        from pglab.go.models.networks import PolicyNet

        if self.sl.max_seconds is None:  # the library's "no cap"; params.yaml gives a safety cap
            raise fail("must be a number > 0.0", None, at="sl.max_seconds")
        try:
            PolicyNet(
                board_size=MIN_BOARD, filters=self.sl.filters, layers=self.sl.layers, first_kernel=self.sl.first_kernel
            )
        except (TypeError, ValueError) as e:
            raise fail(str(e), at="sl") from None
        return self


class GoRL(RLParams):
    """Stage go_rl: REINFORCE self-play of p_rho against the opponent pool."""

    final_eval_games: EvenGames = Field(description="games of the headline rl_vs_sl_winrate")


class ValueNetShape(ParamsModel):
    """pglab.go.models.networks.ValueNet's arguments but the board size."""

    filters: Annotated[int, Int(ge=1, le=512)] = Field(description="convolution filters per layer")
    layers: Annotated[int, Int(ge=2, le=20)] = Field(description="convolution layers")
    first_kernel: Annotated[int, Int(ge=1, le=MIN_BOARD)] = Field(description="side of the first layer's kernel")
    hidden: Count = Field(description="units of the fully connected layer")
    colour_plane: Annotated[bool, Bool()] = Field(description="the colour to play as an input plane")
    bottleneck_relu: Annotated[bool, Bool()] = Field(description="a ReLU on the 1-channel 1x1 convolution")
    ownership_head: Annotated[bool, Bool()] = Field(
        False,
        description="KataGo's auxiliary head: each point's final owner, trained beside v (go_value.train."
        "ownership_weight); the ablation refits without it",
    )

    @model_validator(mode="after")
    def _builds(self) -> ValueNetShape:
        from pglab.go.models.networks import ValueNet

        try:
            ValueNet(board_size=MIN_BOARD, **self.model_dump())
        except (TypeError, ValueError) as e:
            raise ValueError(str(e)) from None
        return self


class Floor(ParamsModel):
    positions: Annotated[int, Int(ge=2)] = Field(description="held-out test positions s_{U+1} continued")
    continuations: Annotated[int, Int(ge=2)] = Field(description="M games of p_rho from each (f_hat needs M >= 2)")


class GoValue(ParamsModel):
    """Stage go_value: one position per self-play game vs all positions of fewer games, two v_theta."""

    games: Annotated[int, Int(ge=4)] = Field(description="one position per game")
    u_max: Count = Field(description="U ~ unif{1..u_max} (AlphaGo: 450 on 19x19)")
    batch: Count = Field(description="games played at once")
    test_fraction: Annotated[float, Float(gt=0.0, le=0.5)] = Field(description="share of games held out")
    net: ValueNetShape = Field(description="pglab.go.models.networks.ValueNet")
    trunk_from_sigma: Annotated[bool, Bool()] = Field(
        False,
        description="start v_theta's convolutions from p_sigma's (net.filters, layers and first_kernel must be "
        "p_sigma's); false: a random initialisation",
    )
    train: ValueParams = Field(description="pglab.go.training.value_fit.ValueConfig, the same for both datasets")
    floor: Floor = Field(description="the noise floor E[1 - v*(s)^2] of the test MSE")
    curve: Annotated[list[Annotated[float, Float(gt=0.0, le=1.0)]], Unique()] = Field(
        description="test MSE vs training games: fits on these shares (nested), and on all"
    )


class Checkpoints(ParamsModel):
    sl: Annotated[str, Str()] = Field(description="p_sigma (go_sl)")
    rollout: Annotated[str, Str()] = Field(description="p_pi (go_rollout)")
    rl: Annotated[str, Str()] = Field(description="p_rho (go_rl)")
    value: Annotated[str, Str()] = Field(description="v_theta (go_value)")


class ExtendedPair(ParamsModel):
    pair: list[Annotated[str, Str()]] = Field(description="one of featured.pairs")
    games: Count = Field(description="its games in all (round robin's and featured.games included)")


class Featured(ParamsModel):
    games: Count = Field(description="games in all (round robin's included) of each featured pair")
    pairs: list[list[Annotated[str, Str()]]] = Field(description="the pairs the headline claims rest on")
    extended: list[ExtendedPair] = Field(
        default_factory=list,
        description="featured pairs that play more than `games` (a claim that needs a narrower interval); their "
        "further games come after every featured pair's, so the other games keep their seeds",
    )


class Elo(ParamsModel):
    anchor_rating: Number = Field(description="the Elo given to GNU Go at the lowest level in gnugo_levels")
    bootstrap: Annotated[int, Int(ge=10)] = Field(description="bootstrap resamples of the games for the CIs")
    ridge: Positive = Field(description="ridge penalty of the Bradley-Terry fit")


class Pachi(ParamsModel):
    playouts: Annotated[list[Annotated[int, Int(ge=PACHI_MIN_PLAYOUTS)]], Unique()] = Field(
        description="one Pachi entrant pachi_p<N> per count: N playouts per move on one thread (a ladder the Elo "
        f"fit places; Pachi's search needs >= {PACHI_MIN_PLAYOUTS}; empty: no Pachi)",
    )
    equal_time: Annotated[int, Int(ge=0)] = Field(
        description="the entry of playouts whose CPU time per move matches MCTS lambda 0.5's (measured, both times "
        "reported): mcts_winrate_vs_pachi_equal_time is MCTS's win rate against it (0: none)",
    )


class Paired(ParamsModel):
    entrants: Annotated[list[Annotated[str, Str()]], Unique()] = Field(
        description="entrants that each play the same openings (seed and colour) against `opponent`"
    )
    opponent: Annotated[str, Str()] = Field(description="their common opponent")
    games: Annotated[int, Int(ge=0)] = Field(description="openings: each entrant plays one game per opening (0: none)")


class GoEval(ParamsModel):
    """Stage go_eval: the MCTS agents and the tournament among them, the policies and GNU Go.

    The search budget is ``mcts.simulations`` per move (``max_seconds`` must be 0: games depend on
    params and seed only), and every pair plays (a tournament with holes biases the Bradley-Terry fit).
    """

    checkpoints: Checkpoints = Field(description="written by go_sl, go_rollout, go_rl and go_value")
    policies: Annotated[list[Annotated[str, Choice("random", "rollout", "sl", "rl")]], Unique()] = Field(
        description="agents without search: uniform random, p_pi, p_sigma, p_rho"
    )
    lambdas: Annotated[list[Probability], Unique()] = Field(description="one MCTS entrant per mixing constant")
    mcts: MCTSConfig = Field(description="pglab.go.search.mcts.MCTSConfig")
    gnugo_levels: Annotated[list[Level], Field(min_length=1), Unique()] = Field(
        description="the lowest level is the Elo anchor and the scorer"
    )
    games_per_pair: Count = Field(description="every pair (the Elo round robin), colours alternating")
    featured: Featured = Field(description="the pairs the headline claims rest on: `games` games each in all")
    max_moves: Annotated[int, Int(ge=0)] = Field(
        description="0: OpenSpiel's 2 N^2 only; else a game stops here and is scored"
    )
    policy_sampling: Annotated[bool, Bool()] = Field(description="the policies sample their moves")
    rollout_impl: Annotated[str, Choice("numpy", "fast")] = Field(
        description="fast: compiled p_pi playouts (pglab.go.models.rollout_compiled); numpy: rollout.playout_batch"
    )
    elo: Elo = Field(description="Bradley-Terry fit and its bootstrap")
    paired: Paired = Field(description="paired games: the same openings for each entrant (the lambda claim's CI)")
    pachi: Pachi = Field(description="Pachi entrants (the MCTS program of AlphaGo's tournament)")

    @model_validator(mode="before")
    @classmethod
    def _skip_pairs_is_gone(cls, data: Any) -> Any:
        if isinstance(data, dict) and "skip_pairs" in data:
            raise fail(
                "removed: every pair plays (give the pairs the claims rest on more games with featured.pairs / "
                "featured.games)",
                at="skip_pairs",
            )
        return data

    @model_validator(mode="after")
    def _tournament(self) -> GoEval:
        from pglab.go.play.tournament import entrant_names

        if self.mcts.max_seconds != 0:
            raise fail(
                "must be 0 in go_eval (a fixed number of simulations per move, never a wall-clock cap, so games "
                "do not depend on the machine)",
                self.mcts.max_seconds,
                at="mcts.max_seconds",
            )
        if self.pachi.equal_time and self.pachi.equal_time not in self.pachi.playouts:
            raise fail(
                f"must be 0 or one of pachi.playouts ({', '.join(map(str, self.pachi.playouts)) or 'none'})",
                self.pachi.equal_time,
                at="pachi.equal_time",
            )
        names = entrant_names(
            {
                "policies": self.policies,
                "lambdas": self.lambdas,
                "gnugo_levels": self.gnugo_levels,
                "pachi": {"playouts": self.pachi.playouts},
            }
        )
        if len(names) < 2:
            raise fail("a tournament needs at least two entrants", names)
        featured = self.featured
        if featured.games < self.games_per_pair:
            raise fail(
                f"must be >= games_per_pair ({self.games_per_pair}): a featured pair plays more games than the "
                "round robin",
                featured.games,
                at="featured.games",
            )
        for i, name in enumerate(self.paired.entrants):
            if name not in names:
                raise fail(f"must be one of {', '.join(names)}", name, at=f"paired.entrants[{i}]")
        if self.paired.opponent not in names or self.paired.opponent in self.paired.entrants:
            raise fail(
                f"must be one of {', '.join(names)} and not one of paired.entrants",
                self.paired.opponent,
                at="paired.opponent",
            )
        seen: set[frozenset[str]] = set()
        for i, pair in enumerate(featured.pairs):
            if len(pair) != 2 or pair[0] == pair[1]:
                raise fail("must be a pair of two entrant names", pair, at=f"featured.pairs[{i}]")
            for j, name in enumerate(pair):
                if name not in names:
                    raise fail(f"must be one of {', '.join(names)}", name, at=f"featured.pairs[{i}][{j}]")
            if frozenset(pair) in seen:
                raise fail(f"{pair!r} is listed twice", at=f"featured.pairs[{i}]")
            seen.add(frozenset(pair))
        extended: set[frozenset[str]] = set()
        for i, more in enumerate(featured.extended):
            if frozenset(more.pair) not in seen or len(more.pair) != 2:
                raise fail("must be one of featured.pairs", more.pair, at=f"featured.extended[{i}].pair")
            if frozenset(more.pair) in extended:
                raise fail(f"{more.pair!r} is listed twice", at=f"featured.extended[{i}].pair")
            extended.add(frozenset(more.pair))
            if more.games <= featured.games:
                raise fail(
                    f"must be > featured.games ({featured.games}): an extended pair plays more games",
                    more.games,
                    at=f"featured.extended[{i}].games",
                )
        return self


class Report(ParamsModel):
    """Stage report: the report of every stage's results."""

    title: Annotated[str, Str()] = Field(description="the report's title")


class Params(ParamsModel):
    """params.yaml: the profile, the seed and one section per DVC stage."""

    profile: Annotated[str, Choice(*PROFILES)] = Field(
        description="default; tiny (tests) or paper (hours) deep-merge experiments/profiles/<profile>.yaml over it"
    )
    seed: Annotated[int, Int(ge=0)] = Field(description="every unit's random stream derives from (seed, unit key)")
    gradient_study: GradientStudy
    learning: Learning
    gait: Gait
    go_expert_data: GoExpertData
    go_rollout: RolloutParams = Field(description="p_pi: pglab.go.models.rollout_numpy.RolloutConfig without the seed")
    go_sl: GoSL
    go_rl: GoRL
    go_value: GoValue
    go_eval: GoEval
    deep_gradients: DeepGradients
    report: Report


Section = Literal[
    "gradient_study",
    "learning",
    "gait",
    "go_expert_data",
    "go_rollout",
    "go_sl",
    "go_rl",
    "go_value",
    "go_eval",
    "deep_gradients",
]


def validate_params(raw: dict) -> dict:
    """The whole params mapping, validated: the values as given (ints as floats where numbers are expected)."""
    try:
        return Params.model_validate(raw, context=PARAMS_FILE).model_dump(exclude_unset=True)
    except ValidationError as e:
        raise params_error(e) from None


def validate_section(name: Section | str, section: Any) -> dict:
    """One section of params.yaml validated on its own; errors name ``name.key``."""
    model = Params.model_fields[name].annotation
    assert isinstance(model, type) and issubclass(model, ParamsModel), name
    try:
        return model.model_validate(section, context=PARAMS_FILE).model_dump(exclude_unset=True)
    except ValidationError as e:
        raise params_error(e, root=name) from None


def json_schema() -> dict:
    """The JSON schema of params.yaml (docs/params.schema.json: ``pglab schema``)."""
    schema = Params.model_json_schema()
    schema["title"] = "pglab params.yaml"
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema}


__all__ = ["PROFILES", "Params", "ParamsError", "json_schema", "validate_params", "validate_section"]
