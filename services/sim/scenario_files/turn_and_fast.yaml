# The paper's Fig. 8. Her escape legs are faster than the base (up to 1.8 m/s).
name: turn_and_fast
suite: paper
description: >-
  Fig. 8: the target walks off, moves quickly sideways and turns around twice.
map_name: hall
duration_s: 16.0
robot_start: [0.0, -1.0, 0.0]
follow_max_speed: 1.0
people:
  - person_id: target
    is_target: true
    looks:
      face: astronaut
      hair: [122, 92, 58]
      shirt: {pattern: stripes, colour: [196, 38, 44], colour2: [236, 232, 222], period_m: 0.09}
      trousers: {pattern: denim, colour: [44, 58, 104]}
    script:
      start: [2.0, -1.0]
      start_yaw_deg: 180.0
      actions:
        - {kind: pause, seconds: 2.0}
        - {kind: walk, to: [3.6, -1.2], speed: 1.2}
        - {kind: walk, to: [4.8, -0.4], speed: 1.8}
        - {kind: turn, yaw_deg: 180.0}
        - {kind: pause, seconds: 1.2}
        - {kind: walk, to: [5.0, -1.7], speed: 1.6}
        - {kind: turn, yaw_deg: 0.0}
        - {kind: walk, to: [6.0, -0.9], speed: 1.6}
        - {kind: turn, yaw_deg: 170.0}
        - {kind: pause, seconds: 1.0}
        - {kind: walk, to: [5.4, 0.3], speed: 1.7}
        - {kind: turn, yaw_deg: 180.0}
        - {kind: pause, seconds: 2.0}
