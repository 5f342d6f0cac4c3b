"""Figures (matplotlib, from the ``viz`` extra).

The paper's Section 5.3 figures of a trained model, each a function returning the saved path and the
data it drew (a :class:`~sb3_sc.viz.figures.Figure`); :func:`write_report` draws them all with a page.
"""

from sb3_sc.viz.clusters import plot_cluster_partition, plot_maze_model
from sb3_sc.viz.control import plot_occupancy_matching, plot_route_control
from sb3_sc.viz.coverage import plot_coverage
from sb3_sc.viz.latents import plot_latent_embeddings
from sb3_sc.viz.occupancy import plot_occupancy, plot_reward_approximation
from sb3_sc.viz.overview import write_report
from sb3_sc.viz.page import Explorer, write_page
from sb3_sc.viz.plane import Plane
from sb3_sc.viz.planning import plot_plan_modes, plot_plans
from sb3_sc.viz.training import plot_training_curves
from sb3_sc.viz.values import plot_value_map
from sb3_sc.viz.waypoints import plot_planner

__all__ = ["Explorer", "Plane", "plot_cluster_partition", "plot_coverage", "plot_latent_embeddings",
           "plot_maze_model", "plot_occupancy", "plot_occupancy_matching", "plot_plan_modes", "plot_planner",
           "plot_plans", "plot_reward_approximation", "plot_route_control", "plot_training_curves",
           "plot_value_map", "write_page", "write_report"]
