# Issue 18. As back_turned_return, with a second person in clothes like hers (the same striped
# shirt in a slightly other red, darker jeans) and 7 cm taller: while the target is hidden behind
# the wall she comes along the corridor from the west, crosses the doorway with her side and back
# to the robot and stops further east, her back to it; then the target comes back the same way and
# stops short of her. Both are back-turned whenever the robot can see them: body re-identification
# must refuse the other one and may accept the target only with a clear margin over her.
name: similar_clothes
suite: extra
description: >-
  Two people in similar clothes, one the target, both back-turned: while the target is hidden
  behind the wall the other comes along the corridor through the robot's view and stops further
  on; the target comes back the same way, her back to the robot, and stops short of her.
map_name: hall
duration_s: 32.0
robot_start: [1.5, -2.6, 90.0]
follow_distance_m: 1.2
follow_max_speed: 1.2
follow_pursuit: true
people:
  - person_id: target
    is_target: true
    looks:
      face: astronaut
      hair: [122, 92, 58]
      shirt: {pattern: stripes, colour: [196, 38, 44], colour2: [236, 232, 222], period_m: 0.09}
      trousers: {pattern: denim, colour: [44, 58, 104]}
    script:
      start: [1.5, -0.6]
      start_yaw_deg: -90.0
      actions:
        - {kind: pause, seconds: 2.0}
        - {kind: walk, to: [1.5, 0.0], speed: 0.6}
        - {kind: walk, to: [1.5, 3.3], speed: 0.85}
        - {kind: walk, to: [4.9, 3.3], speed: 0.85}
        - {kind: walk, to: [4.9, 4.45], speed: 0.85}
        - {kind: walk, to: [2.9, 4.45], speed: 0.85}
        - {kind: wait_until, time_s: 21.0}
        - {kind: walk, to: [4.1, 4.7], speed: 0.85}
        - {kind: walk, to: [4.6, 4.85], speed: 0.6}
        - {kind: pause, seconds: 0.5}
        - {kind: walk, to: [5.15, 4.62], speed: 0.5}
        - {kind: walk, to: [5.45, 4.3], speed: 0.5}
        - {kind: walk, to: [6.1, 4.9], speed: 0.85}
        - {kind: walk, to: [6.6, 5.3], speed: 0.85}
        - {kind: walk, to: [7.2, 5.3], speed: 0.85}
        - {kind: pause, seconds: 2.0}
  - person_id: lookalike
    looks:
      face: pexels_langer
      height_scale: 1.04
      hair: [60, 44, 30]
      shirt: {pattern: stripes, colour: [184, 44, 52], colour2: [230, 226, 214], period_m: 0.1}
      trousers: {pattern: denim, colour: [36, 48, 90]}
    script:
      start: [-0.3, 5.3]
      start_yaw_deg: 0.0
      actions:
        - {kind: wait_until, time_s: 13.0}
        - {kind: walk, to: [4.0, 4.8], speed: 1.0}
        - {kind: walk, to: [5.4, 4.95], speed: 0.9}
        - {kind: walk, to: [6.4, 5.8], speed: 0.9}
        - {kind: walk, to: [8.4, 5.8], speed: 0.9}
        - {kind: turn, yaw_deg: 20.0}
        - {kind: pause, seconds: 30.0}
