# Issue 19: walking pace, 1.0-1.3 m/s (the base: 1.2 m/s), with stops as walking people stop.
# (Written from its Python definition of session 7; the people ramp their speed in and out of stops.)
name: corridor_walk
suite: extra
description: The target walks east along the hall at 1.0 m/s, stops, walks on at 1.15 m/s and then 1.3 m/s (faster
  than the base), stops, turns north and walks on at 1.0 m/s, stops.
map_name: hall
duration_s: 22.0
robot_start: [-0.6, -1.0, 0.0]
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
    start: [1.4, -1.0]
    start_yaw_deg: 180.0
    actions:
    - kind: pause
      seconds: 2.0
    - kind: walk
      to: [1.5999999999999999, -1.0]
      speed: 0.4
    - kind: walk
      to: [2.0, -1.0]
      speed: 0.75
    - kind: walk
      to: [3.3, -1.0]
      speed: 1.0
    - kind: walk
      to: [3.3000000000000003, -1.0]
      speed: 1.0
    - kind: walk
      to: [3.48, -1.0]
      speed: 0.7
    - kind: walk
      to: [3.5700000000000003, -1.0]
      speed: 0.4
    - kind: walk
      to: [3.6, -1.0]
      speed: 0.15
    - kind: pause
      seconds: 1.5
    - kind: walk
      to: [3.8000000000000003, -1.0]
      speed: 0.45999999999999996
    - kind: walk
      to: [4.2, -1.0]
      speed: 0.8624999999999999
    - kind: walk
      to: [5.4, -1.0]
      speed: 1.15
    - kind: walk
      to: [7.7, -1.0]
      speed: 1.3
    - kind: walk
      to: [7.88, -1.0]
      speed: 0.9099999999999999
    - kind: walk
      to: [7.97, -1.0]
      speed: 0.52
    - kind: walk
      to: [8.0, -1.0]
      speed: 0.195
    - kind: pause
      seconds: 1.0
    - kind: turn
      yaw_deg: 90.0
    - kind: walk
      to: [8.0, -0.8]
      speed: 0.4
    - kind: walk
      to: [8.0, -0.4]
      speed: 0.75
    - kind: walk
      to: [8.0, 1.7]
      speed: 1.0
    - kind: walk
      to: [8.0, 1.7]
      speed: 1.0
    - kind: walk
      to: [8.0, 1.88]
      speed: 0.7
    - kind: walk
      to: [8.0, 1.97]
      speed: 0.4
    - kind: walk
      to: [8.0, 2.0]
      speed: 0.15
    - kind: turn
      yaw_deg: -90.0
    - kind: pause
      seconds: 3.0
    turn_rate_dps: 300.0
  is_target: true
follow_distance_m: 1.2
follow_max_speed: 1.2
leash_m: 100.0
follow_pursuit: true
