"""Every gradient estimator of the lecture, each mapping (theta, budget, seed) to g_hat."""

from pglab.estimators.registry import ESTIMATORS, EstimatorInfo, available, estimate, estimator, get
from pglab.estimators.score_function import (
    Estimates,
    reinforce,
    reinforce_baseline,
    reinforce_no_discount_weight,
    reinforce_optimal_baseline,
)

__all__ = [
    "ESTIMATORS",
    "EstimatorInfo",
    "Estimates",
    "available",
    "estimate",
    "estimator",
    "get",
    "reinforce",
    "reinforce_baseline",
    "reinforce_no_discount_weight",
    "reinforce_optimal_baseline",
]
