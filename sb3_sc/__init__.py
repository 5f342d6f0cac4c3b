"""sb3_sc: Successor Clusters for unsupervised zero-shot RL, on Stable-Baselines3.

Importing the package registers the ``SC/*`` benchmark environments (``sc_envs``).
"""

from pathlib import Path

import sc_envs
from sb3_sc import exploration  # noqa: F401  (registers the "rnd" collection policy)
from sb3_sc.common.datasets import DatasetError, OfflineDataset
from sb3_sc.common.envs import GoalObservation, make_env
from sb3_sc.fb import FBTD3
from sb3_sc.goal import GoalTD3
from sb3_sc.planning import HierarchicalSC
from sb3_sc.sctd3 import SCTD3, CostAwareSC
from sb3_sc.wrappers import ClusterRewardWrapper, TaskConditionedObservation, ZeroShotWrapper

__version__ = (Path(__file__).parent / "version.txt").read_text().strip()
sc_envs.register()

__all__ = ["FBTD3", "SCTD3", "ClusterRewardWrapper", "CostAwareSC", "DatasetError", "GoalObservation", "GoalTD3",
           "HierarchicalSC", "OfflineDataset", "TaskConditionedObservation", "ZeroShotWrapper", "__version__",
           "make_env"]
