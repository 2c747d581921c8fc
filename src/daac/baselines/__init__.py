"""Policies that are not compositions of trained skills."""

from daac.baselines.dwa import DWAConfig, DWAPolicy

__all__ = ["DWAConfig", "DWAPolicy"]
