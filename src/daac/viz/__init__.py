"""Plots and animations of recorded runs and episodes (never re-simulate)."""
