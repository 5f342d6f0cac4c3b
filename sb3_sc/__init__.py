"""sb3_sc: Successor Clusters for unsupervised zero-shot RL, on Stable-Baselines3.

Importing the package registers the ``SC/*`` benchmark environments (``sc_envs``).
"""

from pathlib import Path

import sc_envs
from sb3_sc.common.datasets import DatasetError, OfflineDataset

__version__ = (Path(__file__).parent / "version.txt").read_text().strip()
sc_envs.register()

__all__ = ["DatasetError", "OfflineDataset", "__version__"]
