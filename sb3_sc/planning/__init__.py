"""Planning over what a trained SC model learned: the data's transition graphs, the cluster MDP, HierarchicalSC."""

from sb3_sc.common.transition_graph import Routes, TransitionGraph
from sb3_sc.planning.agent import AgentState, HierarchicalSC, Plan, task_mode
from sb3_sc.planning.cluster_mdp import ClusterPlan, value_iteration

__all__ = ["AgentState", "ClusterPlan", "HierarchicalSC", "Plan", "Routes", "TransitionGraph", "task_mode",
           "value_iteration"]
