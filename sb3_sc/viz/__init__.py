"""Figures (matplotlib, from the ``viz`` extra)."""

from sb3_sc.viz.clusters import plot_maze_model
from sb3_sc.viz.coverage import plot_coverage
from sb3_sc.viz.training import plot_training_curves

__all__ = ["plot_coverage", "plot_maze_model", "plot_training_curves"]
