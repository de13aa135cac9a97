"""Agents, GTP client and engine, matches, the tournament and its Elo ladder."""
