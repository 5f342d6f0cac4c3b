"""Planning over what a trained SC model learned: the data's transition graphs, the cluster MDP, HierarchicalSC."""

from sb3_sc.planning.agent import AgentState, HierarchicalSC, Plan, default_mode
from sb3_sc.planning.cluster_mdp import ClusterPlan, value_iteration
from sb3_sc.planning.graph import Routes, TransitionGraph

__all__ = ["AgentState", "ClusterPlan", "HierarchicalSC", "Plan", "Routes", "TransitionGraph", "default_mode",
           "value_iteration"]
