"""Accuracy along the road: per edge and segment, network plots, edgeData, elevation profiles.

:mod:`~analysis.maps.along`: the error along a route, binned by station, under the designed slope and curvature
:mod:`~analysis.maps.edgedata`: the per-edge accuracy as a SUMO edgeData file for sumo-gui
:mod:`~analysis.maps.elevation`: a route's true altitude against the altitude an estimator's slope implies
:mod:`~analysis.maps.maps`: ``massgrade map``: the tables, the edgeData file and the PNGs
:mod:`~analysis.maps.network_plot`: the network in plan, every edge coloured by a per-edge metric
:mod:`~analysis.maps.pooled`: ``massgrade map`` over several runs of one network, pooled
:mod:`~analysis.maps.segments`: accuracy per network edge, per (route, edge) and per fixed-length segment
"""

from analysis.maps.along import distance_profile
from analysis.maps.edgedata import attribute_name, write_edgedata
from analysis.maps.elevation import segment_altitude, segment_slope_bands
from analysis.maps.maps import MapPass, format_edge_table, run_map, select_routes, write_maps
from analysis.maps.network_plot import NetworkShapes, plot_network
from analysis.maps.pooled import pooled_map
from analysis.maps.segments import (
    SegmentAccuracy, grouped_accuracy, grouped_sums, quantiles_over_trucks, station_m, truck_bin_means,
)

__all__ = [
    "MapPass", "NetworkShapes", "SegmentAccuracy", "attribute_name", "distance_profile", "format_edge_table",
    "grouped_accuracy", "grouped_sums", "plot_network", "pooled_map", "quantiles_over_trucks", "run_map",
    "segment_altitude", "segment_slope_bands", "select_routes", "station_m", "truck_bin_means", "write_edgedata",
    "write_maps",
]
