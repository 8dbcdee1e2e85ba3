"""Topological maps: exploration, agent-generated and designer graphs, storage, statistics."""

from topovln.maps.bank import NodePanoramaBank
from topovln.maps.build import MapsConfig, build_maps
from topovln.maps.construction import PredefinedConfig, agent_generated_graph, predefined_graph
from topovln.maps.exploration import ExplorationConfig, Trajectory, explore
from topovln.maps.reachability import (
    N_EDGE_CATEGORIES,
    ReachabilityConfig,
    edge_category,
    reachability,
)
from topovln.maps.store import MapStore, node_feature_path
from topovln.maps.topomap import EDGE_FRAMES, MAP_KINDS, TopoMap

__all__ = [
    "EDGE_FRAMES",
    "MAP_KINDS",
    "N_EDGE_CATEGORIES",
    "ExplorationConfig",
    "MapStore",
    "NodePanoramaBank",
    "node_feature_path",
    "MapsConfig",
    "PredefinedConfig",
    "ReachabilityConfig",
    "TopoMap",
    "Trajectory",
    "agent_generated_graph",
    "build_maps",
    "edge_category",
    "explore",
    "predefined_graph",
    "reachability",
]
