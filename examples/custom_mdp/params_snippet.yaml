# Envs from the plugin (merge under gradient_study.envs of params.yaml):
gradient_study:
  envs:
    chain4:                                  # by import path (examples/custom_mdp on PYTHONPATH)
      mdp: "pglab_custom_mdp:chain"
      n_states: 4
      slip: 0.1
      horizon: 20
      theta: [0.0, 0.5]
    chain4_file:                             # the same arrays from a file: python examples/custom_mdp/make_npz.py
      mdp: file
      path: examples/custom_mdp/chain.npz    # relative to where dvc (or pglab) runs: the repository root
      theta: [0.0, 0.5]
