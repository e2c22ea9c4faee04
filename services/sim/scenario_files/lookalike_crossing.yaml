# Issue 19: a person in her clothes crosses ~0.7 m in front of the following robot, between it and her (at ~6.5 s, seed 1, lockstep), her box's depth falls by less than the depth-jump limit.
# (Written from its Python definition of session 7; the people ramp their speed in and out of stops.)
name: lookalike_crossing
suite: extra
description: The target walks east across the hall at 0.8 m/s; a person dressed like her crosses from the south
  about 0.7 m in front of the following robot, between it and her, and walks on north.
map_name: hall
duration_s: 16.0
robot_start: [-0.5, -1.0, 0.0]
people:
- person_id: target
  looks:
    face: astronaut
    height_scale: 1.0
    skin: [214, 170, 140]
    hair: [122, 92, 58]
    shirt:
      pattern: stripes
      colour: [196, 38, 44]
      colour2: [236, 232, 222]
      period_m: 0.09
      noise: 8.0
    trousers:
      pattern: denim
      colour: [44, 58, 104]
      colour2: [60, 60, 60]
      period_m: 0.08
      noise: 8.0
    shoes: [35, 30, 30]
  script:
    start: [1.5, -1.0]
    start_yaw_deg: 180.0
    actions:
    - kind: pause
      seconds: 2.0
    - kind: walk
      to: [7.6, -1.0]
      speed: 0.8
    - kind: turn
      yaw_deg: 180.0
    - kind: pause
      seconds: 2.0
    turn_rate_dps: 300.0
  is_target: true
- person_id: lookalike
  looks:
    face: pexels_langer
    height_scale: 0.98
    skin: [214, 170, 140]
    hair: [150, 112, 74]
    shirt:
      pattern: stripes
      colour: [196, 38, 44]
      colour2: [236, 232, 222]
      period_m: 0.09
      noise: 8.0
    trousers:
      pattern: denim
      colour: [44, 58, 104]
      colour2: [60, 60, 60]
      period_m: 0.08
      noise: 8.0
    shoes: [35, 30, 30]
  script:
    start: [4.4, -3.4]
    start_yaw_deg: 90.0
    actions:
    - kind: wait_until
      time_s: 4.6
    - kind: walk
      to: [4.4, 2.5]
      speed: 1.2
    - kind: walk
      to: [2.0, 3.3]
      speed: 1.0
    turn_rate_dps: 300.0
  is_target: false
follow_distance_m: 1.2
follow_max_speed: 1.2
leash_m: 100.0
follow_pursuit: true
