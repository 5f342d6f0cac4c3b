"""Data collectors beyond random/OU play, used by ``OfflineDataset.collect(policy=...)``: URLB's RND agent."""

from sb3_sc.common.datasets import register_collector
from sb3_sc.exploration.explorer import CPU_SIZES, URLB_SIZES, RNDExplorer, RNDSizes
from sb3_sc.exploration.policies import URLBTD3Policy
from sb3_sc.exploration.rnd import RND, RNDReplayBuffer, RunningMeanStd

# OfflineDataset.collect(policy="rnd"): URLB's RND agent at the CPU sizes, its replay as large as the collection
register_collector("rnd", lambda env, n_transitions, seed: RNDExplorer(env, buffer_size=min(n_transitions, 1_000_000),
                                                                     seed=seed))

__all__ = ["CPU_SIZES", "RND", "URLB_SIZES", "RNDExplorer", "RNDReplayBuffer", "RNDSizes", "RunningMeanStd",
           "URLBTD3Policy"]
