# The TurtleBot3 World arena from its real ROS map (map_server YAML + PGM),
# toured through successive goals between the 3 x 3 pillars.
name: turtlebot3-tour
description: a tour of four goals around the pillars of the real TurtleBot3 World map
world:
  map: ../maps/turtlebot3_world/map.yaml
episodes:
  - start: [-2.0, -0.5, 0.0]
    goals: [[-0.5, -1.6], [1.6, -0.5], [0.5, 1.6], [-1.6, 0.5]]
max_steps_per_goal: 400
