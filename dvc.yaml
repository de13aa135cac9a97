# The pipeline: params.yaml (+ experiments/profiles/<profile>.yaml) -> experiments/*.py -> metrics, plots -> reports.
# Each stage lists its params by key, so changing one stage's params reruns only it and what follows.
# Every out is `persist: true`: DVC would otherwise delete it before running the stage, and a stage that
# then fails (bad params, a kill) would lose the last good result.  The drivers replace outs atomically.
stages:
  gradient_study:
    cmd: python experiments/gradient_study.py
    deps:
      - experiments/gradient_study.py
      - src/pglab/mdp
      - src/pglab/envs
      - src/pglab/policies
      - src/pglab/estimators
      - src/pglab/analysis
      - src/pglab/studies/gradient.py
      - src/pglab/studies/gradient_reduce.py
      - src/pglab/tracking/dvc_outputs.py
      - src/pglab/io.py
    params:
      - profile
      - seed
      - gradient_study
      - experiments/profiles/tiny.yaml:
          - gradient_study
      - experiments/profiles/paper.yaml:
          - gradient_study
    outs:
      - data/gradient_study:
          persist: true
    metrics:
      - metrics/gradient_study.json:
          cache: false
          persist: true
    plots:
      - plots/gradient_study/quality.csv:
          cache: false
          persist: true
          x: budget
          y: mse
      - plots/gradient_study/ratios.csv:
          cache: false
          persist: true
          x: budget
          y: value
      - plots/gradient_study/cost.csv:
          cache: false
          persist: true
          x: budget
          y: seconds_per_estimate
      - plots/gradient_study/optimal_ratios.csv:
          cache: false
          persist: true
          x: budget
          y: value
      - plots/gradient_study/fd_vs_sf.csv:
          cache: false
          persist: true
          x: d
          y: value

  learning:
    cmd: python experiments/learning.py
    deps:
      - experiments/learning.py
      - src/pglab/learning
      - src/pglab/mdp
      - src/pglab/envs
      - src/pglab/policies
      - src/pglab/estimators
      - src/pglab/tracking/dvc_outputs.py
      - src/pglab/io.py
    params:
      - profile
      - seed
      - learning
      - experiments/profiles/tiny.yaml:
          - learning
      - experiments/profiles/paper.yaml:
          - learning
    outs:
      # units/ (the stored units: a rerun computes only what is missing or changed)
      - data/learning:
          persist: true
    metrics:
      - metrics/learning.json:
          cache: false
          persist: true
    plots:
      - plots/learning/curves.csv:
          cache: false
          persist: true
          x: episodes
          y: J
      - plots/learning/sutton_barto.csv:
          cache: false
          persist: true
          x: episode
          y: return
      - plots/learning/aliased.csv:
          cache: false
          persist: true
          x: cell
          y: success
      - plots/learning/pennies.csv:
          cache: false
          persist: true
          x: p
          y: q
      - plots/learning/pendulum.csv:
          cache: false
          persist: true
          x: env_steps
          y: return

  gait:
    cmd: python experiments/gait.py
    deps:
      - experiments/gait.py
      - src/pglab/gait
      - src/pglab/estimators/finite_difference.py
      - src/pglab/tracking/dvc_outputs.py
      - src/pglab/io.py
    params:
      - profile
      - seed
      - gait
      - experiments/profiles/tiny.yaml:
          - gait
      - experiments/profiles/paper.yaml:
          - gait
    outs:
      # units/ (the stored searches: the only resume), learned/, runs.json
      - data/gait:
          persist: true
      - reports/figures/gait_filmstrip.png:
          persist: true
    metrics:
      - metrics/gait.json:
          cache: false
          persist: true
    plots:
      - plots/gait/curves.csv:
          cache: false
          persist: true
          x: evaluations
          y: speed_mm_s
      - plots/gait/params.csv:
          cache: false
          persist: true
          x: param
          y: learned

  go_expert_data:
    cmd: python experiments/go_expert_data.py
    deps:
      - experiments/go_expert_data.py
      - src/pglab/go
      - src/pglab/tracking/dvc_outputs.py
      - src/pglab/io.py
    params:
      - profile
      - seed
      - go_expert_data
      - experiments/profiles/tiny.yaml:
          - go_expert_data
      - experiments/profiles/paper.yaml:
          - go_expert_data
    outs:
      # sgf/, train.npz, test.npz; units/ (the stored games: a killed run resumes from them)
      - data/go/expert:
          persist: true
    metrics:
      - metrics/go_expert_data.json:
          cache: false
          persist: true

  go_rollout:
    cmd: python experiments/go_rollout.py
    deps:
      - experiments/go_rollout.py
      - src/pglab/go
      - src/pglab/tracking/dvc_outputs.py
      - src/pglab/io.py
      - data/go/expert
    params:
      - profile
      - seed
      - go_rollout
      - experiments/profiles/tiny.yaml:
          - go_rollout
      - experiments/profiles/paper.yaml:
          - go_rollout
    outs:
      # p_pi; its meta holds the per-epoch history go_sl reports beside p_sigma
      - data/go/rollout/rollout_policy.pt:
          persist: true
    metrics:
      - metrics/go_rollout.json:
          cache: false
          persist: true
    plots:
      - plots/go_rollout/accuracy.csv:
          cache: false
          persist: true
          x: epoch
          y: test_accuracy

  go_sl:
    cmd: python experiments/go_sl.py
    deps:
      - experiments/go_sl.py
      - src/pglab/go
      - src/pglab/tracking/dvc_outputs.py
      - src/pglab/io.py
      - data/go/expert
      - data/go/rollout/rollout_policy.pt
    params:
      - profile
      - seed
      - go_sl
      - experiments/profiles/tiny.yaml:
          - go_sl
      - experiments/profiles/paper.yaml:
          - go_sl
    outs:
      # sl_policy.pt, games_vs_gnugo/*.sgf
      - data/go/sl:
          persist: true
    metrics:
      - metrics/go_sl.json:
          cache: false
          persist: true
    plots:
      - plots/go_sl/accuracy.csv:
          cache: false
          persist: true
          x: epoch
          y: test_accuracy

  go_rl:
    cmd: python experiments/go_rl.py
    deps:
      - experiments/go_rl.py
      - src/pglab/go
      - src/pglab/tracking/dvc_outputs.py
      - src/pglab/io.py
      - data/go/sl/sl_policy.pt
    params:
      - profile
      - seed
      - go_rl
      - go_expert_data.board_size
      - go_expert_data.komi
      - experiments/profiles/tiny.yaml:
          - go_rl
          - go_expert_data
      - experiments/profiles/paper.yaml:
          - go_rl
    outs:
      # rl_policy.pt (p_rho, loaded by go_eval); units/ (the final evaluation; a killed run's iterations)
      - data/go/rl:
          persist: true
    metrics:
      - metrics/go_rl.json:
          cache: false
          persist: true
    plots:
      - plots/go_rl/winrate.csv:
          cache: false
          persist: true
          x: iteration
          y: winrate
      - plots/go_rl/training.csv:
          cache: false
          persist: true
          x: iteration
          y: train_winrate

  go_value:
    cmd: python experiments/go_value.py
    deps:
      - experiments/go_value.py
      - src/pglab/go
      - src/pglab/tracking/dvc_outputs.py
      - src/pglab/io.py
      - data/go/sl/sl_policy.pt
      - data/go/rl/rl_policy.pt
    params:
      - profile
      - seed
      - go_value
      - go_expert_data.komi
      - experiments/profiles/tiny.yaml:
          - go_value
          - go_expert_data
      - experiments/profiles/paper.yaml:
          - go_value
    outs:
      # value_net.pt (v_theta on one position per game, loaded by go_eval), value_net_all_positions.pt,
      # units/ (the self-play chunks and both fits: a killed run resumes from them)
      - data/go/value:
          persist: true
    metrics:
      - metrics/go_value.json:
          cache: false
          persist: true
    plots:
      - plots/go_value/mse.csv:
          cache: false
          persist: true
          x: epoch
          y: test_mse
      - plots/go_value/mse_vs_games.csv:   # test MSE (one per game) vs training games, with 95% CIs
          cache: false
          persist: true
          x: games
          y: mse
  go_eval:
    cmd: python experiments/go_eval.py
    deps:
      - experiments/go_eval.py
      - src/pglab/go
      - src/pglab/tracking/dvc_outputs.py
      - src/pglab/io.py
      - data/go/sl/sl_policy.pt
      - data/go/rollout/rollout_policy.pt
      - data/go/rl/rl_policy.pt
      - data/go/value/value_net.pt
    params:
      - profile
      - seed
      - go_eval
      - go_expert_data.board_size
      - go_expert_data.komi
      - experiments/profiles/tiny.yaml:
          - go_eval
          - go_expert_data
      - experiments/profiles/paper.yaml:
          - go_eval
    outs:
      # sgf/ (one file per game), units/ (the stored games: a killed run resumes from them)
      - data/go/eval:
          persist: true
    metrics:
      - metrics/go_eval.json:
          cache: false
          persist: true
    plots:
      - plots/go_eval/elo.csv:
          cache: false
          persist: true
          x: entrant
          y: elo

  report:
    cmd: python experiments/report.py
    deps:
      - experiments/report.py
      - src/pglab/report
      - metrics/gradient_study.json
      - plots/gradient_study/quality.csv
      - plots/gradient_study/ratios.csv
      - plots/gradient_study/cost.csv
      - plots/gradient_study/optimal_ratios.csv
      - plots/gradient_study/fd_vs_sf.csv
      - metrics/learning.json
      - plots/learning/curves.csv
      - plots/learning/sutton_barto.csv
      - plots/learning/aliased.csv
      - plots/learning/pennies.csv
      - plots/learning/pendulum.csv
      - metrics/gait.json
      - plots/gait/curves.csv
      - plots/gait/params.csv
      - reports/figures/gait_filmstrip.png
      - metrics/go_expert_data.json
      - metrics/go_rollout.json
      - plots/go_rollout/accuracy.csv
      - metrics/go_sl.json
      - plots/go_sl/accuracy.csv
      - metrics/go_rl.json
      - plots/go_rl/winrate.csv
      - plots/go_rl/training.csv
      - metrics/go_value.json
      - plots/go_value/mse.csv
      - metrics/go_eval.json
      - plots/go_eval/elo.csv
    params:
      - profile
      - report
      - experiments/profiles/tiny.yaml:
          - report
      - experiments/profiles/paper.yaml:
          - report
    outs:
      - reports/index.html:
          persist: true
      - reports/report.pdf:
          persist: true
      - reports/tables:
          persist: true
    metrics:
      - metrics/claims.json:
          cache: false
          persist: true
