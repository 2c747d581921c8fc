# One obstacle of every kind in a 10 m square (used by tests/test_scenario_file.py).
name: all-kinds
world:
  bounds: [-5, -5, 5, 5]
  obstacles:
    - circle: {center: [2, 2], radius: 0.5}
    - box: {center: [3, -3], size: [2, 1], yaw: 1.5707963267948966}
    - polygon: {points: [[0, -3], [1, -3], [0.5, -2]]}
    - wall: {from: [-4, -4], to: [-1, -4], thickness: 0.2}
episodes:
  - start: [0, 0, 0]
    goals: [[3, 3], [-3, -1]]
  - start: [-2, 2, 1.5]
    goals: [[2.6, 2.0]]    # 0.1 m from the circle: a goal may be close to an obstacle
max_steps_per_goal: 300
robot: {radius: 0.2}
lidar: {beams: 36, fov_deg: 180, range: [0.1, 3.5], noise_std: 0.0}
description: One obstacle of every kind.
