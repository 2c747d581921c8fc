"""daac: Danger-aware Adaptive Composition of DRL agents for mapless navigation."""

__version__ = "0.1.0"
