"""One colour per estimator, method and family in every figure, from colour-blind-safe palettes.

Colours come from Okabe & Ito (2008) and Paul Tol's "muted" scheme, both
designed to stay distinguishable under the common colour-vision deficiencies.
Fourteen estimators cannot all get mutually distinct safe hues, so figures never
draw more than one family per panel when they show many estimators (see
:data:`FAMILIES`); within a family every colour is distinct, and the family's
line style tells families apart where they share a panel.
"""

from __future__ import annotations

OKABE_ITO = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky": "#56B4E9",
    "green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "purple": "#CC79A7",
}
TOL_MUTED = {
    "rose": "#CC6677",
    "indigo": "#332288",
    "sand": "#DDCC77",
    "green": "#117733",
    "cyan": "#88CCEE",
    "wine": "#882255",
    "teal": "#44AA99",
    "olive": "#999933",
    "purple": "#AA4499",
}
NEUTRAL = "#777777"

COLORS = {
    # score-function estimators
    "reinforce": OKABE_ITO["vermillion"],
    "reinforce_baseline": OKABE_ITO["blue"],
    "reinforce_optimal_baseline": OKABE_ITO["sky"],
    "reinforce_no_discount_weight": TOL_MUTED["wine"],
    # critic-based estimators
    "ac_q": OKABE_ITO["orange"],
    "ac_advantage": TOL_MUTED["olive"],
    "ac_td": TOL_MUTED["purple"],
    "ac_compatible": OKABE_ITO["green"],
    "ac_generic": OKABE_ITO["purple"],
    "ac_gae": TOL_MUTED["cyan"],
    # finite differences
    "fd_forward": TOL_MUTED["indigo"],
    "fd_central": TOL_MUTED["teal"],
    "fd_lstsq": TOL_MUTED["rose"],
    "fd_lstsq_joint": TOL_MUTED["green"],
    "fd_kohl_stone": OKABE_ITO["black"],
    # learners and methods named after the estimator they use
    "actor_critic_gae": TOL_MUTED["purple"],
    "kohl_stone": OKABE_ITO["black"],
    "central": TOL_MUTED["teal"],
    "lstsq_joint": TOL_MUTED["green"],
    "hill_climb": TOL_MUTED["rose"],
    # AlphaGo's networks
    "sl": OKABE_ITO["blue"],
    "rollout": OKABE_ITO["orange"],
    "rl": OKABE_ITO["vermillion"],
    "one_per_game": OKABE_ITO["green"],
    "all_positions": OKABE_ITO["vermillion"],
}

FAMILIES = {
    "score function": ["reinforce", "reinforce_baseline", "reinforce_optimal_baseline", "reinforce_no_discount_weight"],
    "critic": ["ac_q", "ac_advantage", "ac_td", "ac_compatible", "ac_generic", "ac_gae"],
    "finite differences": ["fd_forward", "fd_central", "fd_lstsq", "fd_lstsq_joint", "fd_kohl_stone"],
}
FAMILY_COLORS = {
    "score function": OKABE_ITO["blue"],
    "critic": OKABE_ITO["orange"],
    "finite differences": OKABE_ITO["green"],
    "other": NEUTRAL,
}
FAMILY_STYLES = {"score function": "-", "critic": "--", "finite differences": ":", "other": "-"}
# Fallback cycle for series without a fixed colour (e.g. step sizes): distinct, safe, in this order.
CYCLE = [OKABE_ITO[key] for key in ("blue", "vermillion", "green", "orange", "purple", "sky", "black")]


def family(name: str) -> str:
    """The estimator family of ``name`` ('other' for anything else)."""
    return next((family_name for family_name, names in FAMILIES.items() if name in names), "other")


def color(name: str, index: int = 0) -> str:
    """The fixed colour of ``name``, else the ``index``-th colour of :data:`CYCLE`."""
    return COLORS.get(name, CYCLE[index % len(CYCLE)])


def linestyle(name: str) -> str:
    return FAMILY_STYLES[family(name)]
