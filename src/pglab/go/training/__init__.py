"""The three phases' data and learning: GNU Go expert games, SL, RL self-play, the value net."""
