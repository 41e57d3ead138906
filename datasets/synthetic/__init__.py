"""The simulated robot: procedural floors, a webcam model, and the thesis's sessions on them.

See ``docs/synthetic-data.md`` for what the floors look like and why each
nuisance has the magnitude it has.
"""

from ._camera import Camera, render_view
from ._dataset import record_dataset
from ._floors import FLOOR_KINDS, Floor, render_floor
from ._lighting import DayLight, LightingModel
from ._survey import StopErrors, make_offmap_queries, make_queries, make_survey

__all__ = ["FLOOR_KINDS", "Camera", "DayLight", "Floor", "LightingModel", "StopErrors", "make_offmap_queries",
           "make_queries", "make_survey", "record_dataset", "render_floor", "render_view"]
