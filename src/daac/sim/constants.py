"""Paper constants, each beside the equation or table it comes from.

Everything here is a default: configs (``daac.sim.config``) carry the values
actually used, so a user can change them without editing this file.
"""

from __future__ import annotations

import math

import numpy as np

# Table 1: the five discrete actions, (linear m/s, angular rad/s).
ACTIONS: np.ndarray = np.array(
    [
        [0.4, 0.0],  # a1: straight
        [0.2, 0.2],  # a2: gentle left
        [0.2, -0.2],  # a3: gentle right
        [0.1, 0.3],  # a4: sharp left
        [0.1, -0.3],  # a5: sharp right
    ],
    dtype=np.float64,
)
ACTIONS.setflags(write=False)
NUM_ACTIONS: int = 5

# Section 4.1: "For every 0.2 seconds, the Q-values are calculated"; eq. (12) Delta t.
DT: float = 0.2

# Section 4.1: Kobuki-based Turtlebot2; its base is 354 mm across.
ROBOT_RADIUS: float = 0.177

# Section 4.1: lidar, 108 beams over a 270 degree FOV, range [0.06, 4.0] m, N(0, 0.01).
LIDAR_BEAMS: int = 108
LIDAR_FOV: float = math.radians(270.0)
LIDAR_RANGE_MIN: float = 0.06
LIDAR_RANGE_MAX: float = 4.0
LIDAR_NOISE_STD: float = 0.01  # read as a standard deviation in metres (Gazebo's convention)

# Eq. (10) and section 4.1: goal-reaching reward.
C_REACH: float = 0.3  # c_reach^g, metres
R_REACH: float = 10.0  # R_reach
C_P: float = 2.0  # c_p^g
C_T_GOAL: float = 0.01  # c^g (written c_t^g in section 4.1)

# Eq. (12) and section 4.1: obstacle-avoidance reward.
R_CRASH: float = -10.0
C_T_AVOID: float = 0.01  # c_t^o
MOTION_WEIGHT: float = 1.0  # weight of eq. (12)'s v cos(w) dt: 1 as written
C_DANGER: float = 0.5  # c_danger^o: listed in 4.1, used by no equation (see docs/design.md)

# Table 2: episode caps.
GOAL_MAX_STEPS: int = 250
AVOID_MAX_STEPS: int = 500

# Eqs. (15)-(18): DAAC composition.
K_D: float = 4.0  # eq. (16) decay factor
C_T_COMPOSE: float = 1.0  # eq. (16) threshold c_T
D_L: float = 2.0  # eq. (18) clip distance for the Avoidance network input, metres
# Eq. (15) D_g, metres: the paper gives no value. Ours for the paper setup, chosen with
# benchmarks/ablate_compose.py on validation episodes (docs/RESULTS.md).
D_G: float = 1.5

# Not from the paper: the largest |x| or |y| of any point of a world, metres (a 2 000 km
# square: far beyond any room, small enough that float32 geometry and squared distances
# stay finite). Scenario files (daac.sim.scenario_schema) and map images are held to it.
COORD_MAX: float = 1e6
