# Issue 18. The target walks off slowly with her back to the robot and stops ~2.4 m ahead of it,
# still back-turned; a passer-by crosses between them, stands 1 s right in front of the robot
# (hiding her wholly) and walks on; she stays back-turned, then walks on away across the hall and
# turns left. Only her body can tell that the person behind the passer-by is still her.
name: passer_between
suite: extra
description: >-
  The target stops with her back to the robot; a passer-by stands 1 s between them, hiding her,
  and walks on; she walks on away from the robot, never facing it.
map_name: hall
duration_s: 22.0
robot_start: [0.0, -1.0, 0.0]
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
      start: [2.0, -1.0]
      start_yaw_deg: 180.0
      actions:
        - {kind: pause, seconds: 2.0}
        - {kind: walk, to: [3.6, -1.0], speed: 0.6}
        - {kind: wait_until, time_s: 13.0}
        - {kind: walk, to: [6.0, -1.0], speed: 0.85}
        - {kind: walk, to: [7.4, 0.6], speed: 0.85}
        - {kind: pause, seconds: 3.0}
  - person_id: passer_by
    looks:
      face: pexels_langer
      height_scale: 1.02
      hair: [150, 112, 74]
      shirt: {pattern: checks, colour: [40, 92, 160], colour2: [226, 220, 200], period_m: 0.12}
      trousers: {pattern: solid, colour: [52, 50, 48]}
    script:
      start: [3.05, 2.0]
      start_yaw_deg: -90.0
      actions:
        - {kind: wait_until, time_s: 7.5}
        - {kind: walk, to: [3.05, -1.0], speed: 1.1}
        - {kind: pause, seconds: 1.0}
        - {kind: walk, to: [3.05, -3.4], speed: 1.1}
        - {kind: pause, seconds: 20.0}
