"""Torch-free DAAC: load a folder written by ``daac export`` and decide on numpy.

    from daac.runtime import Navigator
    nav = Navigator.load("nav-export")
    action = nav.act(scan, (d_g, phi_g))
    v, w = nav.velocity(action)

Imports numpy, safetensors and :mod:`daac.errors` only (never torch, numba or
gymnasium), so it runs on a robot's computer beside ROS.
"""

from daac.runtime.bundle import FORMAT_NAME, FORMAT_VERSION, read_bundle, write_bundle
from daac.runtime.navigator import Decision, LidarLayout, Navigator
from daac.runtime.rules import RuntimeRule, rule_from_json

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "Decision",
    "LidarLayout",
    "Navigator",
    "RuntimeRule",
    "read_bundle",
    "rule_from_json",
    "write_bundle",
]
