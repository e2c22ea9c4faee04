# humanfollow in containers: one container per process, a Zenoh router in the middle.
#
#   docker compose --profile sim up --build        # the whole system on the simulator
#   docker compose --profile robot up -d           # the real robot (RealSense camera)
#   HF_RECORDING=/data/walk.mcap docker compose --profile replay up
#   HF_ROS2_ROUTER=tcp/<robot>:7447 docker compose --profile ros2 up -d   # a ROS 2 robot (docs/ros2.md)
#
# Compose profiles match the launcher profiles of deploy/profiles.yaml (`humanfollow up sim`
# runs the same services with the same commands, without Docker); tests/deploy checks that.
# Every service's command is its console entry point (== its folder under services/ == its
# compose service name). Endpoints come from the environment (HF_ZENOH_*, see shared/settings.py).
name: humanfollow

x-humanfollow: &humanfollow
  image: humanfollow:0.1.0
  build:
    context: .
    dockerfile: deploy/Dockerfile
    args:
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
  volumes:
    - recordings:/data

# The healthcheck: does the service's liveliness token show on the bus (deploy/healthcheck.py)?
x-healthcheck: &healthcheck
  interval: 30s
  timeout: 10s
  retries: 3
  start_period: 30s

services:
  router:
    image: eclipse/zenoh:1.10.2    # same Zenoh version as the eclipse-zenoh Python package
    command: ["-c", "/etc/humanfollow/router.json5"]
    volumes:
      - ./deploy/zenoh/router-compose.json5:/etc/humanfollow/router.json5:ro
    ports:
      # host processes can join (--connect tcp/127.0.0.1:7447); other machines cannot:
      # loopback only (docs/security.md)
      - "127.0.0.1:7447:7447/tcp"
    environment:
      RUST_LOG: ${HF_ROUTER_LOG:-info}
    restart: unless-stopped
    init: true
    # The services share this container's IPC namespace, so its /dev/shm holds their Zenoh
    # shared-memory pools (32 MiB per process publishing arrays: shared/shmpool.py). Where
    # shared memory cannot be used, Zenoh sends the bytes over the link instead.
    ipc: shareable
    shm_size: 256m
    # The image's entrypoint runs zenohd with this command. No healthcheck here: every
    # service's healthcheck opens its session through this router, so a dead router already
    # shows as every service unhealthy.

  sim:
    <<: *humanfollow
    command: ["sim", "--scenario", "short_disappearance", "--realtime"]
    restart: on-failure          # a finished scenario (exit 0) is not restarted
    profiles: [sim]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-m", "deploy.healthcheck", "sim"]

  camera:
    <<: *humanfollow
    command: ["camera", "--source", "realsense"]
    profiles: [robot]
    devices:
      - /dev/bus/usb:/dev/bus/usb  # the RealSense is a USB device
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-m", "deploy.healthcheck", "camera"]

  replay:
    <<: *humanfollow
    command: ["replay", "${HF_RECORDING:-/data/recording.mcap}", "--lockstep"]
    restart: on-failure          # the end of the recording (exit 0) is not restarted
    profiles: [replay]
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
      - "127.0.0.1:8080:8080/tcp"  # the page
      - "127.0.0.1:8765:8765/tcp"  # Foxglove WebSocket
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-m", "deploy.healthcheck", "viewer"]

volumes:
  recordings: {}
