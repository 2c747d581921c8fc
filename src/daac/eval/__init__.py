"""Evaluation: the Policy protocol, the episode runner, metrics, recordings, policy factory.

Import from the submodules (``daac.eval.runner``, ``daac.eval.metrics``,
``daac.eval.trace``, ``daac.eval.policy``, ``daac.eval.factory``); this package
imports nothing itself so that ``import daac.eval.runner`` stays free of torch.
The benchmark that runs every policy on every suite is an application above
this layer (:mod:`daac.bench`), like ``daac.demo``.
"""
