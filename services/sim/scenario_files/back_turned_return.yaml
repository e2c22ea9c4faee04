# Issue 18. The target leaves as in long_disappearance (along the north wall, through the doorway
# and back west behind the wall, where the robot, stopped ~0.5 m short of the door, cannot see her)
# and comes back east behind the wall into the doorway as there, ~1.3 m from the stopped robot, but
# walking on with her side and then her back to it: she never faces it, so only her body can tell
# she is back. She walks on round the robot on the same arc as in long_disappearance (the robot
# turns first, then drives through the middle of the doorway) and away east along the corridor.
name: back_turned_return
suite: extra
description: >-
  The target walks across the hall and along its wall, turns through the door and back behind the
  wall, stays out of view ~5 s, then comes back into the doorway with her side and back to the
  robot and walks on round it and away along the corridor without ever facing it.
map_name: hall
duration_s: 30.0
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
        - {kind: wait_until, time_s: 19.0}
        - {kind: walk, to: [4.1, 4.7], speed: 0.85}
        - {kind: walk, to: [4.6, 4.85], speed: 0.6}
        - {kind: pause, seconds: 0.5}
        - {kind: walk, to: [5.15, 4.62], speed: 0.5}
        - {kind: walk, to: [5.45, 4.3], speed: 0.5}
        - {kind: walk, to: [6.1, 4.9], speed: 0.85}
        - {kind: walk, to: [6.6, 5.3], speed: 0.85}
        - {kind: walk, to: [8.2, 5.3], speed: 0.85}
        - {kind: pause, seconds: 2.0}
