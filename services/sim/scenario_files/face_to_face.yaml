# Not the paper's: for the fault-injection suite (tests/closed_loop/test_faults.py).
name: face_to_face
suite: extra
description: >-
  The target faces the robot ~1.2 m away and steps 0.7 m to one side and back, again and again (the
  robot turns after her): following with her face in view most of the time.
map_name: hall
duration_s: 360.0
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
      start: [3.4, -2.8]
      start_yaw_deg: 180.0
      actions:
        - {kind: pause, seconds: 2.0}
        - kind: repeat
          times: 40
          actions:
            - {kind: walk, to: [3.4, -2.45], speed: 0.5}
            - {kind: turn, yaw_deg: 180.0}
            - {kind: pause, seconds: 2.5}
            - {kind: walk, to: [3.4, -3.15], speed: 0.5}
            - {kind: turn, yaw_deg: 180.0}
            - {kind: pause, seconds: 2.5}
