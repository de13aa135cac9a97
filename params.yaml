# pglab params: the default profile (whole `dvc repro` <= 30 min on 2 cores).
# `profile: tiny` (tests, <= 5 min) or `profile: paper` (hours) deep-merges
# experiments/profiles/<profile>.yaml over these values:
#   dvc exp run -S profile=tiny
profile: default
seed: 0

gradient_study:
  # Each env: `mdp` (default: the label) and its builder's arguments, plus the
  # theta at which the gradient is measured (a list, or {seed, scale} for
  # theta ~ scale * N(0, I)).  The horizon is part of the task: the exact
  # solver uses the same T as the sampler.
  envs:
    short_corridor:
      horizon: 100
      theta: [0.0, 0.5]       # Pr[right] = 0.38, left of the optimum 0.586
    aliased_gridworld:
      horizon: 20
      theta: {seed: 1, scale: 0.5}
  estimators: [reinforce, reinforce_baseline]
  budgets: [2, 4, 16, 64, 256]  # episodes per estimate
  repetitions: 200              # K independent estimates per budget
  bootstrap: 1000               # bootstrap resamples for every CI

gait:
  # Kohl & Stone (2004), lecture §9.5.1: the 12-parameter Aibo trot learned by
  # finite-difference policy gradient.  Every method gets the same traversal
  # budget (each perturbed policy x repeats is one traversal, as on the robot).
  methods: [kohl_stone, central, lstsq_joint, hill_climb]
  seeds: 3             # runs per method, seeded seed, seed+1, ...; CIs are t intervals over them
  evaluations: 960     # traversals per run (paper: ~1000); 960 = 64 x 15 = 40 x 24 = 60 x 16, so every
                       # method spends exactly the budget
  threads: 0           # rollout threads (0 = every CPU); one batch = one iteration's policies
  search:
    eta: 2.0           # step in epsilon-units on the normalised A (as usually quoted for the paper)
    n_policies: 15     # t: perturbed policies per iteration (paper: 15)
    repeats: 1         # traversals averaged per policy (the paper used 3: see the paper profile)
    epsilon_scale: 1.0 # multiplies the per-parameter epsilon_i (pglab.gait.gait.EPSILON, ~5% of each range)
    monitor_repeats: 0 # > 0: also score theta after every iteration (outside the budget)
    final_repeats: 24  # fresh traversals scoring the start and the learned gait of every run
  evaluation:          # one traversal (pglab.gait.evaluate.EvalConfig; unset keys keep its defaults)
    duration: 1.2      # simulated s: 0.4 s standing up + ramp, then a 0.8 s timed walk
    settle: 0.4
    ramp: 0.25
    timestep: 0.004
  filmstrip:           # start and best learned gait, noiseless, one cycle each
    frames: 6
    width: 240
    height: 180

go_expert_data:
  # AlphaGo phase 1 (Silver et al. 2016; SPEC section 8): there are no offline human games, so
  # the "experts" are GNU Go self-play games (--level L --chinese-rules), each seeded from
  # (seed, game index) with a few uniformly random opening moves for diversity.
  n_games: 500         # ~0.7 s per 9x9 level-1 game per core: ~3-4 min on 2 cores
  level: 1             # GNU Go level of both players (level 10 is ~17x slower per game)
  board_size: 9
  komi: 7.5
  opening_moves: [2, 4]  # [lo, hi]: k ~ U{lo..hi} random legal moves off the first line
  opening_in_tables: false  # the random opening moves are not expert moves: left out of train/test
  test_fraction: 0.2   # share of *games* held out (positions of one game never straddle the split)
  workers: 0           # GNU Go processes (0 = every CPU)

go_sl:
  # The SL policy network p_sigma and the fast rollout policy p_pi, trained on go_expert_data,
  # then timed at batch 1 and played against GNU Go without search.
  sl:                  # pglab.go.train_sl.SLConfig (AlphaGo: 13 layers x 192 filters on 19x19)
    filters: 64
    layers: 6          # including the 1x1 output convolution
    first_kernel: 3    # 5x5: -1.6 points at the same epochs (underfits), 14% more time
    epochs: 6          # ~18 s per epoch on 16 k positions (9x9, 500 games) on one thread
    batch_size: 256
    lr: 0.003          # peak of the one-cycle schedule (AdamW)
    weight_decay: 0.0001
    symmetries: true   # a random one of the 8 board symmetries per position and batch
    max_seconds: 240   # a safety cap (stops at the end of the batch that passes it): ~110 s are needed unloaded
  rollout:             # pglab.go.rollout.RolloutConfig: linear softmax over 3x3 patterns
    epochs: 6
    batch_size: 512
    lr: 0.05
    l2: 0.00001
    tactical: false    # capture/atari features: ~3x the time per move for ~+0.4 points
  evaluation:
    games: 20          # per policy against GNU Go, colors alternating; Wilson 95% CIs
    level: 1           # GNU Go level of the opponent
    timing_states: 200 # random mid-game positions timed at batch 1
    compiled_rollout: true  # p_pi on the compiled board (pglab.go.fast_rollout) for games and timings

report:
  title: "pglab: policy optimization, measured"
