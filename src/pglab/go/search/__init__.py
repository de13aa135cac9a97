"""AlphaGo's search: PUCT MCTS and its priors and leaf evaluators."""
