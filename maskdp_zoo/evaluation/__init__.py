"""Evaluation by the paper's protocol: suites in, scores out."""

from maskdp_zoo.evaluation.harness import (
    RandomPolicy,
    combine_seeds,
    evaluate,
    evaluate_seed,
    run_sequential,
    run_suite,
    score,
)

__all__ = ["evaluate", "evaluate_seed", "combine_seeds", "run_suite", "run_sequential", "score", "RandomPolicy"]
