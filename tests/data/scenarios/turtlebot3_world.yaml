# The packaged turtlebot3_world map, named relative to this file's folder.
name: turtlebot3-world
world:
  map: ../../../src/daac/data/maps/turtlebot3_world/map.yaml
  obstacles:
    - circle: {center: [1.5, 1.5], radius: 0.1}
episodes:
  - start: [-2.0, -0.5, 0.0]
    goals: [[2.0, 0.5], [-2.0, 0.5]]
max_steps_per_goal: 400
