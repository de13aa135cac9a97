# The tiny profile: the real pipeline on small budgets (tests; whole `dvc repro` <= 5 min).
gradient_study:
  budgets: [2, 8, 32]
  repetitions: 50
  bootstrap: 200
gait:
  seeds: 2
  evaluations: 60
  search:
    final_repeats: 8
  evaluation:
    duration: 1.0
    settle: 0.4
    ramp: 0.2
  filmstrip:
    frames: 4
    width: 160
    height: 120
go_expert_data:
  n_games: 30
  board_size: 7
  komi: 5.5
  opening_moves: [1, 3]
  test_fraction: 0.3
go_sl:
  sl:
    filters: 16
    layers: 3
    epochs: 3
    max_seconds: 10
  rollout:
    epochs: 2
  evaluation:
    games: 4
    timing_states: 20
go_eval:
  board_size: 7
  komi: 5.5
  policies: [random]
  lambdas: [0.0, 1.0]
  mcts:
    simulations: 2
    batch_size: 2
  games_per_pair: 1
  skip_pairs: [[random, mcts_lambda_1]]
  elo:
    bootstrap: 100
  workers: 1           # 5 short games: spawning workers (torch imports) costs more than it saves
report: {}
