# humanfollow in containers: one container per process, a Zenoh router in the middle.
#
#   docker compose --profile sim up --build --exit-code-from sim   # the simulator's scenario, to its end
#   docker compose --profile robot up -d                          # the real robot (RealSense camera)
#   HF_RECORDING=/data/walk.mcap docker compose --profile replay up --exit-code-from replay
#   HF_ROS2_ROUTER=tcp/<robot>:7447 docker compose --profile ros2 up -d   # a ROS 2 robot (docs/ros2.md)
#
# Accepted by Compose v2 and by Compose 1.29 (Debian's docker-compose): so no top-level `name:`;
# the project is named after the folder, or COMPOSE_PROJECT_NAME. `./run docker-test` builds the
# image, runs the sim profile to its end and checks the closed-loop figures (docs/deploy.md).
#
# Compose profiles match the launcher profiles of deploy/profiles.yaml (`humanfollow up sim`
# runs the same services with the same commands, without Docker); tests/deploy checks that.
# Every service's command is its console entry point (== its folder under services/ == its
# compose service name). Endpoints come from the environment (HF_ZENOH_*, see shared/settings.py).
#
# Settings from the environment (or an .env file next to this one):
#   HF_ROUTER_BIND   host address the router's port is published on (default 127.0.0.1: this
#                    machine only; 0.0.0.0 exposes it on every interface, see docs/deploy.md)
#   HF_ROUTER_PORT   host port of the router (default 7447)
#   HF_VIEWER_PORT, HF_FOXGLOVE_PORT   host ports of the viewer's page and Foxglove (8080, 8765)
#   HF_SCENARIO, HF_SIM_PACING   the simulator's scenario and pacing (--realtime, --lockstep)
#   HF_IMAGE_EXTRAS  optional dependency groups built into the image (realsense)

x-humanfollow: &humanfollow
  image: humanfollow:0.1.0
  build:
    context: .
    dockerfile: deploy/Dockerfile
    args:
      BASE: ${HF_IMAGE_BASE:-python:3.11-slim}
      EXTRAS: ${HF_IMAGE_EXTRAS:-}
  environment:
    HF_ZENOH_MODE: client
    HF_ZENOH_CONNECT: tcp/router:7447
    HF_ROBOT_ID: ${HF_ROBOT_ID:-robot1}
    HF_LOG_LEVEL: ${HF_LOG_LEVEL:-INFO}
  depends_on:
    router:
      condition: service_started
  restart: unless-stopped
  init: true                      # forwards SIGTERM and reaps children
  ipc: "service:router"           # one /dev/shm for all: frames can go by Zenoh shared memory
  stop_signal: SIGTERM
  stop_grace_period: 5s           # services stop within 2 s on SIGTERM; SIGKILL after 5 s
  # Zenoh locks its shared-memory pools in RAM (32 MiB per process publishing frames): with
  # Docker's default limit (64 KiB or 8 MiB) creating them fails and frames go as bytes.
  ulimits:
    memlock: -1
  volumes:
    - recordings:/data

# The healthcheck (deploy/healthcheck.py): the service is on the bus and doing its work.
# A 10 s interval: each check is a short Zenoh client session, a few hundred ms of CPU; the
# 30 s timeout is for a loaded machine, where starting Python alone can take seconds.
x-healthcheck: &healthcheck
  interval: 10s
  timeout: 30s
  retries: 3
  start_period: 60s

services:
  router:
    # The project's own image runs the Zenoh router (deploy/router.py, the eclipse-zenoh wheel in
    # router mode): the same Zenoh version as every service, and no other image to pull.
    <<: *humanfollow
    # Inside the container it listens on all of the container's interfaces; on the host only
    # the published port below is reachable.
    command: ["router", "--config", "/etc/humanfollow/router.json5", "--listen", "tcp/0.0.0.0:7447",
              "--container-network"]
    volumes:
      - ./deploy/zenoh/router-compose.json5:/etc/humanfollow/router.json5:ro
    ports:
      # host processes can join (--connect tcp/127.0.0.1:7447); other machines cannot:
      # loopback only unless HF_ROUTER_BIND says otherwise (docs/security.md)
      - "${HF_ROUTER_BIND:-127.0.0.1}:${HF_ROUTER_PORT:-7447}:7447/tcp"
    environment:
      HF_LOG_LEVEL: ${HF_LOG_LEVEL:-INFO}
      RUST_LOG: ${HF_ROUTER_LOG:-warn}
    depends_on: {}
    restart: unless-stopped
    # The services share this container's IPC namespace, so its /dev/shm holds their Zenoh
    # shared-memory pools (32 MiB per process publishing arrays: shared/shmpool.py). Docker's
    # default of 64 MiB is too small for the frame pools (shm_open fails with ENOMEM and frames
    # fall back to bytes). Where shared memory cannot be used, Zenoh sends the bytes instead.
    ipc: shareable
    shm_size: 512m
    # No healthcheck here: every service's healthcheck opens its session through this router,
    # so a dead router already shows as every service unhealthy.

  sim:
    <<: *humanfollow
    command: ["sim", "--scenario", "${HF_SCENARIO:-short_disappearance}", "${HF_SIM_PACING:---realtime}"]
    restart: on-failure          # a finished scenario (exit 0) is not restarted
    profiles: [sim]
    # The frame source starts last, once the services it feeds are up (as the launcher does).
    depends_on:
      router: {condition: service_started}
      tracker: {condition: service_healthy}
      reid: {condition: service_healthy}
      motion: {condition: service_healthy}
      pose: {condition: service_healthy}
      recorder: {condition: service_healthy}
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-m", "deploy.healthcheck", "sim"]

  camera:
    <<: *humanfollow
    command: ["camera", "--source", "realsense"]
    profiles: [robot]
    devices:
      - /dev/bus/usb:/dev/bus/usb  # the RealSense is a USB device (udev rules: docs/deploy.md)
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-m", "deploy.healthcheck", "camera"]

  replay:
    <<: *humanfollow
    command: ["replay", "${HF_RECORDING:-/data/recording.mcap}", "--lockstep"]
    restart: on-failure          # the end of the recording (exit 0) is not restarted
    profiles: [replay]
    depends_on:
      router: {condition: service_started}
      tracker: {condition: service_healthy}
      reid: {condition: service_healthy}
      pose: {condition: service_healthy}
      recorder: {condition: service_healthy}
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-m", "deploy.healthcheck", "replay"]

  tracker:
    <<: *humanfollow
    command: ["tracker"]
    profiles: [sim, replay, robot, ros2]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-m", "deploy.healthcheck", "tracker"]

  reid:
    <<: *humanfollow
    command: ["reid"]
    profiles: [sim, replay, robot, ros2]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-m", "deploy.healthcheck", "reid"]

  motion:
    <<: *humanfollow
    command: ["motion"]
    restart: always              # the robot must not be left without its velocity controller
    profiles: [sim, robot, ros2]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-m", "deploy.healthcheck", "motion"]

  pose:
    <<: *humanfollow
    command: ["pose"]
    profiles: [sim, replay, robot, ros2]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-m", "deploy.healthcheck", "pose"]

  recorder:
    <<: *humanfollow
    command: ["recorder", "--out", "${HF_RECORDER_OUT:-/data/run.mcap}"]
    profiles: [sim, replay]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-m", "deploy.healthcheck", "recorder"]

  monitor:
    <<: *humanfollow
    command: ["monitor"]
    profiles: [sim, replay, robot, ros2]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-m", "deploy.healthcheck", "monitor"]

  # The bridge to a ROS 2 robot (docs/ros2.md). Its humanfollow side uses the router above; its
  # ROS side joins the robot's own router (rmw_zenohd, or zenoh-bridge-ros2dds on a DDS robot),
  # so this profile runs beside the robot (a laptop), not on it: the router above takes port 7447.
  ros2:
    <<: *humanfollow
    command: ["ros2"]
    restart: always              # the robot's cmd_vel must not stay without its bridge
    profiles: [ros2]
    environment:
      HF_ZENOH_MODE: client
      HF_ZENOH_CONNECT: tcp/router:7447
      HF_ROBOT_ID: ${HF_ROBOT_ID:-robot1}
      HF_LOG_LEVEL: ${HF_LOG_LEVEL:-INFO}
      HF_ROS2_ROS_CONNECT: ${HF_ROS2_ROUTER:-tcp/host.docker.internal:7447}
      HF_ROS2_WIRE: ${HF_ROS2_WIRE:-rmw_zenoh}
      HF_ROS2_DOMAIN_ID: ${ROS_DOMAIN_ID:-0}
    extra_hosts:
      - host.docker.internal:host-gateway
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-m", "deploy.healthcheck", "ros2"]

  viewer:
    <<: *humanfollow
    command: ["viewer"]
    profiles: [sim, robot]
    environment:
      HF_ZENOH_MODE: client
      HF_ZENOH_CONNECT: tcp/router:7447
      HF_ROBOT_ID: ${HF_ROBOT_ID:-robot1}
      HF_LOG_LEVEL: ${HF_LOG_LEVEL:-INFO}
      HF_VIEWER_HOST: 0.0.0.0     # inside the container; published on the host's loopback only
    ports:
      - "127.0.0.1:${HF_VIEWER_PORT:-8080}:8080/tcp"    # the page
      - "127.0.0.1:${HF_FOXGLOVE_PORT:-8765}:8765/tcp"  # Foxglove WebSocket
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-m", "deploy.healthcheck", "viewer"]

volumes:
  recordings: {}
