"""Run-time safety around any policy, from the scan and the robot model only (torch-free)."""

from daac.safety.shield import Shield, ShieldConfig, ShieldDecision

__all__ = ["Shield", "ShieldConfig", "ShieldDecision"]
