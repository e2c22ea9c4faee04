# Issue 18. Four bystanders stand and chat in the open hall around the target's route; she walks
# in among them, stops ~1 m from each for 3 s with her back to the robot, and walks on past them to
# the far side of the hall, where she turns and stops. They wear other clothes than hers and are
# 0.94-1.05 of her height; some face the robot. The robot following her passes them ~0.8 m off.
name: group_stop
suite: extra
description: >-
  A group of four stands in the hall near the target's route; she walks in among them, stops there
  3 s with her back to the robot, walks on past them and stops at the far side.
map_name: hall
duration_s: 22.0
robot_start: [0.0, -1.0, 0.0]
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
      start: [2.0, -1.0]
      start_yaw_deg: 180.0
      actions:
        - {kind: pause, seconds: 2.0}
        - {kind: walk, to: [5.2, -1.0], speed: 0.85}
        - {kind: pause, seconds: 3.0}
        - {kind: walk, to: [7.4, -0.9], speed: 0.85}
        - {kind: walk, to: [7.6, 1.0], speed: 0.85}
        - {kind: turn, yaw_deg: -90.0}
        - {kind: pause, seconds: 4.0}
  - person_id: bystander_a
    looks:
      face: pexels_langer
      height_scale: 1.05
      hair: [40, 32, 28]
      shirt: {pattern: checks, colour: [40, 92, 160], colour2: [226, 220, 200], period_m: 0.12}
      trousers: {pattern: solid, colour: [52, 50, 48]}
    script: {start: [5.0, -0.1], start_yaw_deg: -90.0}
  - person_id: bystander_b
    looks:
      face: pexels_langer
      height_scale: 0.97
      hair: [150, 112, 74]
      shirt: {pattern: solid, colour: [60, 130, 70]}
      trousers: {pattern: solid, colour: [170, 150, 110]}
    script: {start: [6.0, -0.2], start_yaw_deg: -120.0}
  - person_id: bystander_c
    looks:
      face: pexels_langer
      height_scale: 1.0
      hair: [90, 60, 40]
      shirt: {pattern: knit, colour: [120, 120, 125], colour2: [90, 90, 95]}
      trousers: {pattern: denim, colour: [40, 40, 60]}
    script: {start: [5.9, -1.9], start_yaw_deg: 110.0}
  - person_id: bystander_d
    looks:
      face: pexels_langer
      height_scale: 0.94
      hair: [200, 170, 120]
      shirt: {pattern: plaid, colour: [230, 200, 60], colour2: [60, 50, 40], period_m: 0.15}
      trousers: {pattern: solid, colour: [30, 30, 34]}
    script: {start: [4.8, -2.0], start_yaw_deg: 70.0}
