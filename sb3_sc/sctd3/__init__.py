from sb3_sc.sctd3.cost_aware import CostAwareSC
from sb3_sc.sctd3.policies import SCTD3Policy
from sb3_sc.sctd3.sctd3 import SCTD3

__all__ = ["SCTD3", "CostAwareSC", "SCTD3Policy"]
