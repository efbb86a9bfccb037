"""Pub/sub transports behind one contract (`Bus`): in-process memory, and zenoh.

| module       | holds                                                                     |
|--------------|---------------------------------------------------------------------------|
| `base`       | the `Bus` contract: bounded inboxes, decoders, fault injection, presence, queries |
| `memory`     | the in-process hub (deterministic)                                        |
| `zenoh_bus`  | one zenoh session per bus; configs with multicast off, loopback endpoints |
| `keys`       | the key space, and which message kind each key carries (one table)        |
| `wire`, `ros2` | which keys and encodings carry odometry and commands (ours, ROS 2 CDR)  |
| `session`    | opening buses: one per component (`local_network`), one per process (`open_node_bus`) |
"""

from hsi.transport.base import Bus, BusStats, Inbox
from hsi.transport.keys import Keys
from hsi.transport.memory import MemoryBus, MemoryHub
from hsi.transport.session import local_network, open_node_bus

__all__ = ["Bus", "BusStats", "Inbox", "Keys", "MemoryBus", "MemoryHub", "local_network", "open_node_bus"]
