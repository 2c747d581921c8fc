"""Evaluation: the Policy protocol, the episode runner, metrics, recordings, the benchmark.

Import from the submodules (``daac.eval.runner``, ``daac.eval.metrics``,
``daac.eval.trace``, ``daac.eval.bench``, ``daac.eval.policy``); this package
imports nothing itself so that ``import daac.eval.runner`` stays free of torch.
"""
