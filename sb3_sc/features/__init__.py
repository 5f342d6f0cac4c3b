"""Feature learners (the latent varphi(s), one module each, named in a registry) and the clusterings of it."""

from sb3_sc.features.base import (
    FEATURE_LEARNERS,
    FeatureContext,
    FeatureLearner,
    feature_learner,
    feature_options,
    register_feature_learner,
)
from sb3_sc.features.clustering import Clustering, KCenters, OnlineKMeans
from sb3_sc.features.graph import GraphEncoder
from sb3_sc.features.laplacian import LaplacianEncoder
from sb3_sc.features.minpath import MinpathEncoder
from sb3_sc.features.temporal import TemporalEncoder

__all__ = ["FEATURE_LEARNERS", "Clustering", "FeatureContext", "FeatureLearner", "GraphEncoder", "KCenters",
           "LaplacianEncoder", "MinpathEncoder", "OnlineKMeans", "TemporalEncoder", "feature_learner",
           "feature_options", "register_feature_learner"]
