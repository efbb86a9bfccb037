"""The overhead-camera odometry node of the physical testbed (``hsi track``).

One fixed camera looks down at the arena; every robot carries an ArUco marker (DICT_4X4_50,
0.127 m, id = robot id unless the calibration maps ids). Per frame the node finds the
markers, maps their corners to floor metres with a calibrated homography and publishes each
robot's `Odom`.

| module          | what it holds                                                      |
|-----------------|--------------------------------------------------------------------|
| `marker`        | how a marker sits on a robot (corner order <-> pose)                |
| `aruco`         | detection: frame -> {robot: (x, y, theta)} -> `Odom`                 |
| `calibration`   | the pixel -> floor homography file; making one from points or markers |
| `sources`       | frames from a folder, an image, a video file or a camera            |
| `node`          | `run_tracker` (asyncio, any bus), `track` and `track_command` (CLI)  |
| `render`        | synthetic overhead frames of a world, for tests and the benchmark    |

How to calibrate a camera: ``docs/tracking.md``.
"""

from hsi.tracker.aruco import FrameError, MarkerPose, MarkerTracker
from hsi.tracker.calibration import Calibration, CalibrationError, calibrate_command
from hsi.tracker.node import TrackerStats, run_tracker, track, track_command
from hsi.tracker.sources import SourceError, open_source

__all__ = [
    "Calibration", "CalibrationError", "FrameError", "MarkerPose", "MarkerTracker", "SourceError",
    "TrackerStats", "calibrate_command", "open_source", "run_tracker", "track", "track_command",
]
