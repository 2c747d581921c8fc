"""Numba kernels of the simulator, one module per concern.

* ``state``: the named structures kernels take (world slots, lidar, body,
  robot state) and the shared JIT options and caps;
* ``geometry``: ray hits on segments and discs, point distances, clearance;
* ``raycast``: the grid ray walk, the exact lidar scan and its noise;
* ``motion``: the exact diff-drive arc;
* ``step``: the batched observe/step kernels (serial and threaded);
* ``queries``: clearance and scans of a single World, from Python.

All geometry is float64 in metres. The public names are re-exported here.
"""

from daac.sim.kernels.geometry import (
    chebyshev_free,
    clearance_at,
    grid_distance,
    point_segment_distance,
    ray_circle,
    ray_segment,
)
from daac.sim.kernels.motion import integrate_arc
from daac.sim.kernels.queries import (
    beam_table,
    clearance_batch,
    grid_arrays,
    scan_world,
    world_slots,
)
from daac.sim.kernels.raycast import add_noise, cast_scan, ray_grid
from daac.sim.kernels.state import (
    CLEARANCE_CAP,
    PARALLEL_MIN,
    BodyParams,
    LidarParams,
    RobotState,
    WorldSlots,
)
from daac.sim.kernels.step import (
    move_and_sense,
    observe_one,
    observe_parallel,
    observe_serial,
    step_parallel,
    step_serial,
)

__all__ = [
    "CLEARANCE_CAP",
    "PARALLEL_MIN",
    "BodyParams",
    "LidarParams",
    "RobotState",
    "WorldSlots",
    "add_noise",
    "beam_table",
    "cast_scan",
    "chebyshev_free",
    "clearance_at",
    "clearance_batch",
    "grid_arrays",
    "grid_distance",
    "integrate_arc",
    "move_and_sense",
    "observe_one",
    "observe_parallel",
    "observe_serial",
    "point_segment_distance",
    "ray_circle",
    "ray_grid",
    "ray_segment",
    "scan_world",
    "step_parallel",
    "step_serial",
    "world_slots",
]
