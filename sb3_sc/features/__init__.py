from sb3_sc.features.clustering import Clustering, KCenters, OnlineKMeans
from sb3_sc.features.encoders import GraphEncoder, LaplacianEncoder, MinpathEncoder, TemporalEncoder

__all__ = ["Clustering", "GraphEncoder", "KCenters", "LaplacianEncoder", "MinpathEncoder", "OnlineKMeans",
           "TemporalEncoder"]
