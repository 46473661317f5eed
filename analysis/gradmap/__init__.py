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
from analysis.gradmap.fusion import FusedMap, FusionSettings, fuse
from analysis.gradmap.gradmap_file import GRADE_MAP_COLUMNS, SPREAD_COLUMN, read_grade_map, write_grade_map
from analysis.gradmap.network import SEGMENT_M, RoadNetwork

__all__ = ["GRADE_MAP_COLUMNS", "SEGMENT_M", "SPREAD_COLUMN", "FusedMap", "FusionSettings", "GradeMapResult",
           "RoadNetwork", "format_result", "fuse", "read_grade_map", "run_gradmap", "write_grade_map"]
