"""Figures (matplotlib, from the ``viz`` extra)."""

from sb3_sc.viz.coverage import plot_coverage

__all__ = ["plot_coverage"]
