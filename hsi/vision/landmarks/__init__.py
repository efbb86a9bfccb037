"""Hand landmarks from a colour (or greyscale) camera: MediaPipe's hand models, run in our code.

    from hsi.vision.landmarks import HandLandmarker, HandLandmarks, load_landmarker
    lm = load_landmarker(threads=1, tracking=True)   # weights/hands/*.onnx on onnxruntime, CPU
    hand = lm.find(frame)      # uint8 BGR (H, W, 3) or grey (H, W) -> HandLandmarks | None
    lm.reset()                 # forget the tracked hand (the next find runs the detector)
    lm.stats                   # frames, detector_runs, retries

numpy, OpenCV and onnxruntime only (no torch, no tensorflow, no mediapipe): a robot's process
can import it. Modules, building blocks first: `config` (MediaPipe's constants, typed),
`anchors` (SSD anchors), `square` (rotated square crops and their projection back), `image`
(BGR/grey frames to the models' RGB), `palm` (the detector and its decoding), `hand_model` (the
landmark model), `roi` (crops from a palm or from landmarks), `landmarker` (detection, tracking,
retry), `models` (the shipped files and `load_landmarker`).
"""

from hsi.vision.landmarks.landmarker import HandLandmarker, HandLandmarks, LandmarkerStats
from hsi.vision.landmarks.models import load_landmarker

__all__ = ["HandLandmarker", "HandLandmarks", "LandmarkerStats", "load_landmarker"]
