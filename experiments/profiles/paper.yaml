# The paper profile: publication-sized budgets (hours on 2 cores).
gradient_study:
  budgets: [1, 2, 4, 8, 16, 32, 64, 128, 256, 1024]
  repetitions: 1000
  bootstrap: 5000
learning:
  curves:
    updates: 200
    seeds: 100
    bootstrap: 5000
  sutton_barto:
    runs: 100          # as in the book
  aliased:
    runs: 100
    softmax: {episodes: 3000}
    q_learning: {episodes: 3000}
  pennies:
    iterations: 20000
    runs: 100
  pendulum:
    seeds: 10
    iterations: 100000
    horizon: 1000
    max_env_steps: 300000
    final_episodes: 20
gait:
  seeds: 10
  evaluations: 1080    # 24 Kohl-Stone iterations of 15 policies x 3 traversals (the paper: 23 iterations)
  search:
    repeats: 3
    final_repeats: 50
  evaluation:
    duration: 2.0      # the EvalConfig default: a 1.4 s timed walk
    settle: 0.6
    ramp: 0.4
go_expert_data:
  n_games: 4000        # ~25 min on 2 cores
go_rollout:
  epochs: 10
go_sl:
  sl:
    filters: 128
    layers: 8
    epochs: 8
    max_seconds: 1800
  evaluation:
    games: 100
    timing_states: 500
go_rl:
  iterations: 1000     # ~1 h on one core
  games: 64
  snapshot_every: 50
  eval_every: 50
  eval_games: 200
  final_eval_games: 1000
go_value:
  # sized for v_theta within 0.1 of the noise floor. Default-profile runs (2,000 games): excess MSE - floor
  # 0.110 [0.033, 0.188] at 1,378 training games; an earlier run (1,500 games, ReLU bottleneck) fell from
  # ~0.19 (518 games) to ~0.15-0.17 (1,035); a power law through those, excess ~ n^-0.16, reaches 0.1 near
  # 29,000 training games = ~40,000 games at test_fraction 0.25 (rough: the curve's CIs overlap); 1,000 floor
  # positions shrink the excess CI to about +-0.035.
  games: 40000
  batch: 128
  net:
    filters: 64
    layers: 6
  train:
    epochs: 30
  floor:
    positions: 1000
  curve: [0.03125, 0.0625, 0.125, 0.25, 0.5]
go_eval:
  mcts:
    simulations: 200
  games_per_pair: 10
  gnugo_levels: [1, 5]
report: {}
