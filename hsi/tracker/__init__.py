"""The overhead-camera odometry node of the physical testbed (``hsi track``).

One fixed camera looks down at the arena; every robot carries an ArUco marker (DICT_4X4_50,
0.127 m, id = robot id unless the calibration maps ids). Per frame the node finds the
markers, maps their corners to floor metres with a calibrated homography and publishes each
robot's `Odom`.

| module          | what it holds                                                      |
|-----------------|--------------------------------------------------------------------|
| `marker`        | how a marker sits on a robot (corner order <-> pose)                |
| `detect`        | raw ArUco detection: frame -> pixel corners of each marker          |
| `calibration`   | the pixel -> floor homography file; making one from points or markers |
| `aruco`         | the tracker: frame -> {robot: (x, y, theta)} -> `Odom`               |
| `node`          | `run_tracker`: frames -> odometry on any bus (the process: `hsi.nodes`) |
| `render`        | synthetic overhead frames of a world, for tests and the benchmark    |

How to calibrate a camera: ``docs/tracking.md``.
"""

from hsi.tracker.aruco import FrameError, MarkerPose, MarkerTracker
from hsi.tracker.calibration import Calibration, CalibrationError, calibrate_command
from hsi.tracker.node import TrackerStats, run_tracker

__all__ = [
    "Calibration", "CalibrationError", "FrameError", "MarkerPose", "MarkerTracker", "TrackerStats",
    "calibrate_command", "run_tracker",
]
