"""Evaluation by the paper's protocol: suites in, scores out."""

from maskdp_zoo.evaluation.harness import RandomPolicy, evaluate, run_sequential, run_suite, score

__all__ = ["evaluate", "run_suite", "run_sequential", "score", "RandomPolicy"]
