# Launch profiles of `humanfollow up <profile>` (deploy/launcher.py; models in deploy/profiles.py).
#
# Each service runs as `python -m services.<name> <args>` in start order, after the Zenoh router
# (python -m deploy.router). The frame source (sim, replay, camera) comes last, so that the
# services consuming its frames are up before the first one; stopping signals the services in
# reverse order, the source first. The launcher gives every service the router's endpoint through the
# environment (HF_ZENOH_MODE=client, HF_ZENOH_CONNECT=tcp/127.0.0.1:<port>, HF_ROBOT_ID), the same
# variables docker-compose.yml sets, so a command here is the same command compose runs.
#
# Per service: args, env, module (default services.<name>), restart (on-failure | always |
# never), ends_launch (its clean exit ends the whole launch), bus (inject the endpoints).
# At launch: --set tracker.log-level=DEBUG, --extra sim="--seed 3", --skip recorder,
# --param recording=run.mcap --param out=runs/today.mcap.

restart:
  initial_backoff_s: 0.5     # first restart after half a second, doubling per failure ...
  max_backoff_s: 10.0        # ... up to ten seconds
  stable_after_s: 10.0       # ten seconds of running resets the back-off
  max_failures: 5            # five failures in a row end the launch with exit code 1

profiles:
  sim:
    description: the whole system on the built-in simulator (no camera, no robot)
    params:
      out:
        help: the .mcap file the recorder writes (--param out=runs/today.mcap)
        default: recordings/sim.mcap
    services:
      tracker: {}
      reid: {}
      motion: {}
      pose: {}
      recorder:
        args: [--out, "${out}"]
      monitor: {}
      viewer: {}               # http://127.0.0.1:8080/ and Foxglove on ws://127.0.0.1:8765 (read-only)
      sim:
        args: [--scenario, short_disappearance, --realtime]
        ends_launch: true      # the scenario is over: stop everything

  replay:
    description: re-run the perception services on a recording, frame by frame
    params:
      recording:
        help: the recording to replay (an .mcap file written by the recorder)
      out:
        help: the .mcap file the recorder writes (the replayed run with its new results)
        default: recordings/replay.mcap
    services:
      tracker: {}
      reid: {}
      pose: {}
      recorder:
        args: [--out, "${out}"]
      monitor: {}
      replay:
        args: ["${recording}", --lockstep]
        ends_launch: true      # end of the recording: stop everything

  robot:
    description: the real robot with an Intel RealSense RGB-D camera
    services:
      tracker: {}
      reid: {}
      motion:
        restart: always        # the robot must never be left without its velocity controller
      pose: {}
      monitor: {}
      viewer: {}               # loopback only: reach it over an SSH tunnel, or --set viewer.host=...
      camera:
        args: [--source, realsense]

  ros2:
    description: a ROS 2 robot over Zenoh - camera, odometry and SLAM pose from its topics, cmd_vel to its base
    router: external           # join the robot's rmw_zenohd (--connect, default tcp/127.0.0.1:7447)
    services:
      tracker: {}
      reid: {}
      motion:
        restart: always        # the robot must never be left without its velocity controller
      pose: {}
      monitor: {}
      ros2:
        restart: always        # the bridge to the robot (docs/ros2.md); its frames start the pipeline
