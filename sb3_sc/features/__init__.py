from sb3_sc.features.clustering import Clustering, KCenters, OnlineKMeans
from sb3_sc.features.encoders import LaplacianEncoder, MinpathEncoder

__all__ = ["Clustering", "KCenters", "LaplacianEncoder", "MinpathEncoder", "OnlineKMeans"]
