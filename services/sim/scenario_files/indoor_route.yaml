# The paper's Fig. 13, in the apartment map. The escape into the bedroom is faster than the base.
name: indoor_route
suite: paper
description: >-
  Fig. 13: a long route from the living room through a corridor into a bedroom, with turns, a squat
  (a passer-by crosses meanwhile) and a long disappearance (the target hurries into the bedroom and
  round the corner), then it shows itself again.
map_name: apartment
duration_s: 40.0
robot_start: [0.6, 2.6, 0.0]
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
      start: [2.6, 2.6]
      start_yaw_deg: 180.0
      actions:
        - {kind: pause, seconds: 2.0}
        - {kind: walk, to: [4.6, 3.4], speed: 1.0}
        - {kind: walk, to: [6.8, 2.6], speed: 1.0}
        - {kind: walk, to: [10.4, 1.8], speed: 1.0}
        - {kind: turn, yaw_deg: 90.0}
        - {kind: squat, seconds: 2.0}
        - {kind: walk, to: [10.7, 4.1], speed: 2.2}
        - {kind: walk, to: [11.0, 4.7], speed: 2.2}
        - {kind: walk, to: [13.5, 4.6], speed: 2.2}
        - {kind: wait_until, time_s: 24.0}
        - {kind: walk, to: [12.2, 5.5], speed: 1.0}
        - {kind: turn, yaw_deg: -128.0}
        - {kind: pause, seconds: 3.0}
        - {kind: walk, to: [11.0, 7.8], speed: 1.0}
        - {kind: turn, yaw_deg: -90.0}
        - {kind: pause, seconds: 3.0}
  - person_id: passer_by
    looks:
      face: pexels_langer
      height_scale: 1.02
      hair: [150, 112, 74]
      shirt: {pattern: checks, colour: [40, 92, 160], colour2: [226, 220, 200], period_m: 0.12}
      trousers: {colour: [52, 50, 48]}
    script:
      start: [13.5, 1.6]
      start_yaw_deg: 180.0
      actions:
        - {kind: wait_until, time_s: 7.0}
        - {kind: walk, to: [11.0, 1.6], speed: 1.1}
        - {kind: walk, to: [11.0, 3.9], speed: 1.1}
        - {kind: walk, to: [10.7, 5.0], speed: 1.1}
        - {kind: walk, to: [13.3, 9.3], speed: 1.1}
