"""Wiring: the parts of the system put together as runnable nodes.

| module      | runs                                                                        |
|-------------|-----------------------------------------------------------------------------|
| `run`       | ``hsi run``: everything in one process, each component on its own bus        |
| `world`     | ``hsi world``: the simulator alone (the hub of a simulated testbed)          |
| `robot`     | ``hsi robot``: one robot agent, the process for a Raspberry Pi               |
| `operator`  | ``hsi operator``: the gesture node, scripted or on a camera or a recording   |
| `tracker`   | ``hsi track``: the overhead ArUco tracker                                    |
| `hub`       | ``hsi hub``: a zenoh router alone (a real testbed)                           |
| `status`    | ``hsi status``: who is up and what each robot says                           |
| `report`    | the run's summary, event log and pictures (``hsi run`` and ``hsi world``)     |
| `common`    | clean shutdown on a signal, waiting for the robots                           |

Every node is an importable coroutine function; the CLI only parses arguments and calls one.
A node imports only what its process needs: a robot agent's never reaches the vision side.
"""
