"""Learning with the lecture's estimators (docs/DESIGN.md, "Learning experiments"): what they do when they learn.

Modules (one job each):

- :mod:`~pglab.learning.stats`       mean/t CIs over seeds, IQM with stratified bootstrap CIs;
- :mod:`~pglab.learning.exact_batch` exact J of many thetas (or policies pi) at once, first-passage stats;
- :mod:`~pglab.learning.sb_reinforce` Sutton & Barto's per-step REINFORCE (± baseline), batched over runs;
- :mod:`~pglab.learning.ascent`      gradient ascent with any registry estimator, one theta per seed;
- :mod:`~pglab.learning.aliased`     deterministic policies by enumeration, epsilon-greedy Q-learning (§9.1);
- :mod:`~pglab.learning.pennies`     matching pennies: simultaneous policy gradient, exploitability (§9.1);
- :mod:`~pglab.learning.pendulum`    Gaussian policies on MuJoCo InvertedPendulum-v5 via TorchRL (§9.2);
- :mod:`~pglab.learning.units`       the stage's units of work, :mod:`~pglab.learning.plan` their plan,
  :mod:`~pglab.learning.children` their MLflow child runs, :mod:`~pglab.learning.reduce` the stage's outputs.
"""
