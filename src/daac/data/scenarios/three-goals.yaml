# Fig. 9 of the paper (its real-world test, rebuilt in simulation): an
# irregular room smaller than the 7 x 7 m training room, obstacles of several
# sizes, three goals reached in order, each behind an obstacle; about 4.5 m
# between goal 1 and goal 2.
name: three-goals
description: Fig. 9 - three successive goals, each behind an obstacle, in an irregular room
world:
  obstacles:
    # irregular boundary (6 x 5 m bounding box, a cut corner and a notch)
    - wall: {from: [0.0, 0.0], to: [6.0, 0.0], thickness: 0.1}
    - wall: {from: [6.0, 0.0], to: [6.0, 3.5], thickness: 0.1}
    - wall: {from: [6.0, 3.5], to: [5.0, 5.0], thickness: 0.1}
    - wall: {from: [5.0, 5.0], to: [1.5, 5.0], thickness: 0.1}
    - wall: {from: [1.5, 5.0], to: [1.5, 4.0], thickness: 0.1}
    - wall: {from: [1.5, 4.0], to: [0.0, 4.0], thickness: 0.1}
    - wall: {from: [0.0, 4.0], to: [0.0, 0.0], thickness: 0.1}
    # one obstacle in front of each goal
    - box: {center: [3.2, 0.95], size: [0.4, 0.9], yaw: 0.0}
    - circle: {center: [3.4, 2.75], radius: 0.35}
    - box: {center: [1.3, 3.2], size: [0.7, 0.3], yaw: 0.5}
    # clutter of several sizes
    - circle: {center: [4.9, 3.3], radius: 0.2}
    - circle: {center: [1.9, 1.7], radius: 0.15}
    - box: {center: [5.2, 2.1], size: [0.3, 0.3], yaw: 0.3}
    - circle: {center: [3.6, 4.3], radius: 0.12}
episodes:
  - start: [0.6, 0.6, 0.3]
    goals: [[4.9, 1.0], [2.1, 4.5], [0.7, 2.3]]
max_steps_per_goal: 400
