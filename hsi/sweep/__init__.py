"""Parameter sweeps: a grid of parameters x seeds on a Dask cluster or local processes.

| module    | holds                                                                      |
|-----------|----------------------------------------------------------------------------|
| `grid`    | the seeds, ``--vary``, the grid points and one run's `RunSpec`             |
| `worker`  | one run as a worker runs it, and its row                                   |
| `cluster` | ``--cluster``: a Dask LocalCluster, a Dask scheduler's workers, or processes |
| `table`   | the sweep's folder: ``runs.csv`` appended run by run, resumed              |
| `summary` | ``summary.json``: pooled and per grid point, success with its interval     |
| `plots`   | one PNG per metric against each varied parameter                           |

The command's assembly is `hsi.nodes.sweep`.
"""
