"""What is learned: input features, the policy and value networks, the rollout policy p_pi, checkpoints."""
