# The secure deployment in containers: TLS, one credential per service, the least-privilege ACL,
# from the bundle of `python -m deploy.secure init` (docs/security.md). Layered on top of
# docker-compose.yml:
#
#   python -m deploy.secure init --out secrets/robot1 --install-dir /etc/humanfollow \
#       --host router --host localhost --listen tls/0.0.0.0:7447
#   sudo chown -R 10001 secrets/robot1      # the containers' user must read its own files
#   HF_SECURE_DIR=./secrets/robot1 docker compose -f docker-compose.yml -f deploy/compose.secure.yml \
#       --profile sim up
#
# Each container mounts only its own role's folder (its certificate, key and password) and
# connects with TLS; the router mounts the router folder. `tls/0.0.0.0` is the router
# container's own interfaces; the host still publishes the port on loopback only
# (docker-compose.yml) unless you change that to let other machines in.
x-role: &role
  HF_ZENOH_CONNECT: tls/router:7447

services:
  router:
    command: ["router", "--config", "/etc/humanfollow/router/router.json5"]
    volumes:
      - ${HF_SECURE_DIR:-./secrets/robot1}/router:/etc/humanfollow/router:ro
  sim:
    environment: {<<: *role, HF_ZENOH_CONFIG: /etc/humanfollow/sim/sim.json5}
    volumes: ["${HF_SECURE_DIR:-./secrets/robot1}/sim:/etc/humanfollow/sim:ro"]
  camera:
    environment: {<<: *role, HF_ZENOH_CONFIG: /etc/humanfollow/camera/camera.json5}
    volumes: ["${HF_SECURE_DIR:-./secrets/robot1}/camera:/etc/humanfollow/camera:ro"]
  replay:
    environment: {<<: *role, HF_ZENOH_CONFIG: /etc/humanfollow/replay/replay.json5}
    volumes: ["${HF_SECURE_DIR:-./secrets/robot1}/replay:/etc/humanfollow/replay:ro"]
  tracker:
    environment: {<<: *role, HF_ZENOH_CONFIG: /etc/humanfollow/tracker/tracker.json5}
    volumes: ["${HF_SECURE_DIR:-./secrets/robot1}/tracker:/etc/humanfollow/tracker:ro"]
  reid:
    environment: {<<: *role, HF_ZENOH_CONFIG: /etc/humanfollow/reid/reid.json5}
    volumes: ["${HF_SECURE_DIR:-./secrets/robot1}/reid:/etc/humanfollow/reid:ro"]
  motion:
    environment: {<<: *role, HF_ZENOH_CONFIG: /etc/humanfollow/motion/motion.json5}
    volumes: ["${HF_SECURE_DIR:-./secrets/robot1}/motion:/etc/humanfollow/motion:ro"]
  pose:
    environment: {<<: *role, HF_ZENOH_CONFIG: /etc/humanfollow/pose/pose.json5}
    volumes: ["${HF_SECURE_DIR:-./secrets/robot1}/pose:/etc/humanfollow/pose:ro"]
  recorder:
    environment: {<<: *role, HF_ZENOH_CONFIG: /etc/humanfollow/recorder/recorder.json5}
    volumes: ["${HF_SECURE_DIR:-./secrets/robot1}/recorder:/etc/humanfollow/recorder:ro"]
  monitor:
    environment: {<<: *role, HF_ZENOH_CONFIG: /etc/humanfollow/monitor/monitor.json5}
    volumes: ["${HF_SECURE_DIR:-./secrets/robot1}/monitor:/etc/humanfollow/monitor:ro"]
  viewer:
    environment: {<<: *role, HF_ZENOH_CONFIG: /etc/humanfollow/viewer/viewer.json5}
    volumes: ["${HF_SECURE_DIR:-./secrets/robot1}/viewer:/etc/humanfollow/viewer:ro"]
  ros2:
    environment: {<<: *role, HF_ZENOH_CONFIG: /etc/humanfollow/ros2/ros2.json5}
    volumes: ["${HF_SECURE_DIR:-./secrets/robot1}/ros2:/etc/humanfollow/ros2:ro"]
