"""Wiring: the parts of the system put together as runnable nodes.

| module      | runs                                                                        |
|-------------|-----------------------------------------------------------------------------|
| `run`       | ``hsi run``: everything in one process, each component on its own bus        |
| `sweep`     | ``hsi sweep``: seeded runs in parallel processes, one table                  |
| `world`     | ``hsi world``: the simulator alone (the hub of a simulated testbed)          |
| `robot`     | ``hsi robot``: one robot agent, the process for a Raspberry Pi               |
| `operator`  | ``hsi operator``: the gesture node, scripted or on a camera or a recording   |
| `tracker`   | ``hsi track``: the overhead ArUco tracker                                    |
| `hub`       | ``hsi hub``: a zenoh router alone (a real testbed)                           |
| `status`    | ``hsi status``: who is up and what each robot says                           |
| `console`   | ``hsi console`` (the page on the bus, optionally recording) and ``hsi replay --console`` |
| `scenario`  | what a command line asks for, assembled and checked before anything starts: the world with its overrides, the eyes, the console's address, the whole of ``hsi run`` |
| `summary`   | a run's summary as ``hsi run`` and ``hsi world`` print it |
| `report`    | the run's summary (outcome from `hsi.outcome`), event log and pictures (``hsi run``, ``hsi world``) |
| `common`    | the buses of a process, plain or secure (`network`, `node_bus`); clean shutdown on a signal; waiting for the robots |

Every node is an importable coroutine function; the CLI only parses arguments and calls one.
A node imports only what its process needs: a robot agent's never reaches the vision side.
"""
