from sb3_sc.goal.goaltd3 import GoalTD3
from sb3_sc.goal.policies import GoalTD3Policy
from sb3_sc.goal.reacher import GoalReacher

__all__ = ["GoalReacher", "GoalTD3", "GoalTD3Policy"]
