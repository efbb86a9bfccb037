"""Writes the layouts of a run, live or recorded, for Foxglove and for Lichtblick: the 3D panel
(the scene and the laser scans, in the world frame), the operator's camera and the log.

- ``configs/foxglove/hsi.json``: Foxglove's layout, made with the SDK's layout types
  (`foxglove.layouts`, the format the SDK writes), so that its fields are the app's;
- ``configs/foxglove/hsi-lichtblick.json``: the same panels in the older layout format
  (``configById`` and a split tree) that Lichtblick, forked from Foxglove Studio 1.x, imports.

`tests/test_foxglove.py` checks that the shipped files are what this script makes.

    python scripts/foxglove_layout.py          # (re)writes both
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hsi.foxglove.view import SCANS  # noqa: E402

OUT = REPO / "configs" / "foxglove" / "hsi.json"
CLASSIC = REPO / "configs" / "foxglove" / "hsi-lichtblick.json"


def layout(prefix: str = "hsi") -> dict:
    import foxglove.layouts as fl

    topics = {f"/{prefix}/scene": fl.BaseRendererSceneUpdateTopicSettings(visible=True)}
    topics |= {f"/{prefix}/robot/{i}/laser": fl.BaseRendererLaserScanTopicSettings(visible=True) for i in range(SCANS)}
    three_d = fl.ThreeDeePanel(title="swarm", config=fl.ThreeDeeConfig(fixed_frame="world", follow_tf="world", topics=topics))
    image = fl.ImagePanel(title="operator's camera",
                          config=fl.ImageConfig(image_mode=fl.ImageModeConfig(image_topic=f"/{prefix}/operator/image")))
    log = fl.LogPanel(title="gestures, commands, safety", config=fl.LogConfig(topic_to_render=f"/{prefix}/log"))
    right = fl.SplitContainer(direction="column", items=[fl.SplitItem(proportion=1, content=image),
                                                         fl.SplitItem(proportion=1, content=log)])
    content = fl.SplitContainer(direction="row", items=[fl.SplitItem(proportion=2, content=three_d),
                                                        fl.SplitItem(proportion=1, content=right)])
    return json.loads(fl.Layout(content=content).to_json())


def classic(prefix: str = "hsi") -> dict:
    """The Studio 1.x layout (Lichtblick's): panels by id ("3D", "Image", "RosOut" is the Log)."""
    topics = {f"/{prefix}/scene": {"visible": True}} | {f"/{prefix}/robot/{i}/laser": {"visible": True} for i in range(SCANS)}
    return {
        "configById": {
            "3D!hsi": {"followTf": "world", "topics": topics, "layers": {"grid": {"layerId": "foxglove.Grid", "visible": True}}},
            "Image!hsi": {"imageMode": {"imageTopic": f"/{prefix}/operator/image"}},
            "RosOut!hsi": {"topicToRender": f"/{prefix}/log"},
        },
        "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1},
        "layout": {"first": "3D!hsi", "second": {"first": "Image!hsi", "second": "RosOut!hsi", "direction": "column"},
                   "direction": "row", "splitPercentage": 66},
    }


def files() -> dict[Path, str]:
    """What the script writes: path -> text."""
    return {OUT: json.dumps(layout(), indent=2) + "\n", CLASSIC: json.dumps(classic(), indent=2) + "\n"}


def main() -> None:
    for path, text in files().items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
