"""The swarm in Foxglove (and Lichtblick, its open-source fork), through the Foxglove SDK.

| module  | holds                                                                          |
|---------|--------------------------------------------------------------------------------|
| `scene` | pure conversion to Foxglove's schemas (scene, laser scans, transforms, image, log) and the topics |
| `view`  | what is shown, kept from the bus and given out at 10 Hz of the run's clock     |
| `live`  | the live WebSocket server (``--foxglove HOST:PORT``), a component of a run     |

The recording (`hsi.console.recording`) writes the same view's messages into run.mcap.
"""
