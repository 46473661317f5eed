"""The fleet's grade map: every pass's slope estimates fused per segment, its accuracy against passes, the learned net.

:mod:`~analysis.gradmap.network` (segments, topology, truth),
:mod:`~analysis.gradmap.smoother` (RTS over a recorded causal estimate),
:mod:`~analysis.gradmap.passes` (pass measurements of a run),
:mod:`~analysis.gradmap.fusion` (joint map, trip biases and elevation closure),
:mod:`~analysis.gradmap.curve` (accuracy against passes),
:mod:`~analysis.gradmap.export` (netconvert plain XML, edgeData),
:mod:`~analysis.gradmap.gradmap_file` (the ``grade_map.parquet`` format),
:mod:`~analysis.gradmap.command` (``massgrade gradmap``).
"""

from analysis.gradmap.command import GradeMapResult, format_result, run_gradmap
from analysis.gradmap.curve import ALL_CLASSES, CURVE_COLUMNS, accuracy_against_passes, bootstrap_rmse, first_passes
from analysis.gradmap.export import net_segment_slopes
from analysis.gradmap.fusion import FusedMap, FusionSettings, fuse
from analysis.gradmap.gradmap_file import GRADE_MAP_COLUMNS, SPREAD_COLUMN, read_grade_map, write_grade_map
from analysis.gradmap.network import SEGMENT_M, RoadNetwork, check_segment_length, mean_over, segment_bounds
from analysis.gradmap.smoother import rts_random_walk

__all__ = [
    "ALL_CLASSES", "CURVE_COLUMNS", "GRADE_MAP_COLUMNS", "SEGMENT_M", "SPREAD_COLUMN", "FusedMap", "FusionSettings",
    "GradeMapResult", "RoadNetwork", "accuracy_against_passes", "bootstrap_rmse", "check_segment_length",
    "first_passes", "format_result", "fuse", "mean_over", "net_segment_slopes", "read_grade_map", "rts_random_walk",
    "run_gradmap", "segment_bounds", "write_grade_map",
]
