# The paper's Fig. 9. The escape leg (2.2 m/s) is faster than the base; the pillar at (6.5, -2).
name: short_disappearance
suite: paper
description: >-
  Fig. 9: the target hurries off (faster than the base), steps behind a pillar (hidden about a
  second), comes back out towards the robot and faces it.
map_name: hall
duration_s: 16.0
robot_start: [1.0, -2.8, 0.0]
follow_distance_m: 1.2
follow_max_speed: 1.2
people:
  - person_id: target
    is_target: true
    looks:
      face: astronaut
      hair: [122, 92, 58]
      shirt: {pattern: stripes, colour: [196, 38, 44], colour2: [236, 232, 222], period_m: 0.09}
      trousers: {pattern: denim, colour: [44, 58, 104]}
    script:
      start: [3.0, -2.8]
      start_yaw_deg: 180.0
      actions:
        - {kind: pause, seconds: 2.0}
        - {kind: walk, to: [7.6, -2.8], speed: 2.2}
        - {kind: walk, to: [7.6, -1.5], speed: 1.2}
        - {kind: pause, seconds: 0.2}
        - {kind: walk, to: [7.45, -2.75], speed: 1.2}
        - {kind: turn, yaw_deg: 175.0}
        - {kind: pause, seconds: 8.0}
