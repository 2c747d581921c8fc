# Fig. 8 of the paper: the robot starts inside an open corner formed by two
# walls, facing into it; the goal lies beyond the walls. A policy that weighs
# the two skills equally (QD) tends to circle along the top wall; DAAC lets the
# Avoidance network lead only while the corner is close.
name: open-corner
description: Fig. 8 - escape an open corner formed by two walls, then reach the goal behind it
world:
  obstacles:
    - wall: {from: [-1.5, 2.0], to: [2.0, 2.0], thickness: 0.1}
    - wall: {from: [2.0, 2.0], to: [2.0, -1.5], thickness: 0.1}
episodes:
  - start: [0.8, 0.8, 0.785398]
    goals: [[3.5, 3.5]]
max_steps_per_goal: 500
