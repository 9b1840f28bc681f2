"""The recognition record's coordinate keys (records.Recognition, the JSON contract), kept apart
from the records so that what only moves a record between frames (the planner, the CLI's bag
output) need not import the perception behind them."""

# The (3,) points and directions (finger_points, (k, 3), is apart): what a change of frame moves,
# points by the whole transform and directions by its rotation only.
POINT_FIELDS = ("rotation_center", "grasp_point", "door_axis_point", "door_plane_point")
DIRECTION_FIELDS = ("spindle_axis", "door_axis_direction", "door_plane_normal")
