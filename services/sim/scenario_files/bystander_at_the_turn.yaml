# Issue 19: a man stands 0.65 m off her route inside the corner where she turns; a robot that cuts the corner straight at her drives into him.
# (Written from its Python definition of session 7; the people ramp their speed in and out of stops.)
name: bystander_at_the_turn
suite: extra
description: The target walks east across the hall at 0.9 m/s and turns left (north) at x = 5; a man stands still
  0.65 m off her route inside the corner.
map_name: hall
duration_s: 18.0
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
      to: [5.0, -1.0]
      speed: 0.9
    - kind: walk
      to: [5.0, 2.8]
      speed: 0.9
    - kind: turn
      yaw_deg: -90.0
    - kind: pause
      seconds: 3.0
    turn_rate_dps: 300.0
  is_target: true
- person_id: bystander
  looks:
    face: pexels_langer
    height_scale: 1.02
    skin: [214, 170, 140]
    hair: [150, 112, 74]
    shirt:
      pattern: checks
      colour: [40, 92, 160]
      colour2: [226, 220, 200]
      period_m: 0.12
      noise: 8.0
    trousers:
      pattern: solid
      colour: [52, 50, 48]
      colour2: [60, 60, 60]
      period_m: 0.08
      noise: 8.0
    shoes: [35, 30, 30]
  script:
    start: [4.35, -0.35]
    start_yaw_deg: -150.0
    actions:
    - kind: pause
      seconds: 30.0
    turn_rate_dps: 300.0
  is_target: false
follow_distance_m: 1.2
follow_max_speed: 1.2
leash_m: 100.0
follow_pursuit: true
