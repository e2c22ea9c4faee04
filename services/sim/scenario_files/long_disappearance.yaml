# The target loses the robot the way a walking person does: after ~10 s of steady following at
# 0.85 m/s (a pace at which the motion service's stopping-distance cap still lets the robot hold
# 1.2 m) she walks along the hall's north wall, turns through the doorway (x 4.3-5.5 in the north
# wall, y = 4; the corridor behind it) and back west behind the wall; the trailing robot, cutting
# the corner after her, ends up ~0.5 m short of the door and the west door frame hides her. She
# returns into the doorway at the return spot (4.6, 4.85), ~1.3 m from where that robot stops
# (lockstep, seed 1: at x 4.3-4.45, y 3.45-3.6, facing 75-95 degrees; her head is wholly inside the
# image there, where at x = 4.75 the image border cut it when the robot faced 98-100 degrees),
# turns to -105 degrees to face it, and walks on round it on an arc at about the follow distance
# (the robot turns rather than drives, so it sets off through the middle of the doorway, clear of
# its frame) before leaving through the corridor. The open-loop follower (follow_pursuit) drives
# like the motion service, so recordings show the same story.
name: long_disappearance
suite: paper
description: >-
  Fig. 10: the target walks across the hall and along its wall, turns through the door and back
  behind the wall, stays out of view ~6 s, comes back into the doorway facing the robot and walks
  on.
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
        - {kind: wait_until, time_s: 19.0}
        - {kind: walk, to: [4.1, 4.7], speed: 0.85}
        - {kind: walk, to: [4.6, 4.85], speed: 0.6}
        - {kind: turn, yaw_deg: -105.0}
        - {kind: pause, seconds: 2.0}
        - {kind: turn, yaw_deg: -65.0}
        - {kind: pause, seconds: 0.4}
        - {kind: walk, to: [5.15, 4.62], speed: 0.5}
        - {kind: walk, to: [5.45, 4.3], speed: 0.5}
        - {kind: walk, to: [6.1, 4.9], speed: 0.85}
        - {kind: walk, to: [6.6, 5.3], speed: 0.85}
        - {kind: walk, to: [8.2, 5.3], speed: 0.85}
        - {kind: pause, seconds: 1.0}
