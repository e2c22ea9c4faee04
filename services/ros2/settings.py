"""Settings of the ``ros2`` bridge: topics, frames, domain, QoS, wire mode and distro.

The defaults are the ROS conventions: REP-105 frame names (``base_link``, ``odom``, ``map``),
REP-103 axes (humanfollow uses the same), the usual topic names of a TurtleBot 4 or a RealSense
driver, domain 0, the reliable depth-10 QoS of ``rclcpp::QoS(10)``. Topic names are relative
(resolved against ``namespace``) unless they start with ``/``, as in ROS.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

Wire = Literal["rmw_zenoh", "bridge"]
Distro = Literal["jazzy", "humble"]
Reliability = Literal["reliable", "best_effort"]
RosMode = Literal["auto", "peer", "client"]


class Ros2Settings(BaseModel):
    """Everything the bridge needs besides the bus; read once in ``main()`` (flags, ``HF_ROS2_*``)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    # --- how ROS 2 is spoken ------------------------------------------------------------------
    wire: Wire = Field(default="rmw_zenoh", description="rmw_zenoh: the Zenoh RMW's keys, attachment and "
                       "liveliness tokens; bridge: zenoh-bridge-ros2dds (the topic as the key, CDR only)")
    distro: Distro = Field(default="jazzy", description="jazzy: RIHS01 type hashes; humble: "
                           "TypeHashNotSupported in the key")
    ros_connect: tuple[str, ...] = Field(default=(), description="the robot's Zenoh router for the ROS side "
                                         "(rmw_zenohd, zenoh-bridge-ros2dds), comma separated; default: the bus's "
                                         "--connect (humanfollow joins the robot's router)")
    ros_mode: RosMode = Field(default="auto", description="the ROS side's Zenoh session: peer, as rmw_zenoh "
                              "opens a node (direct links to the robot's nodes on this host, no router hop; "
                              "listens on a loopback port), client (everything through the router), or auto: "
                              "peer when the router is on this host (a loopback endpoint), else client")
    domain_id: int = Field(default=0, ge=0, le=232, description="ROS_DOMAIN_ID (rmw_zenoh keys and tokens)")
    namespace: str = Field(default="", description="ROS namespace of the robot, e.g. /robot1 (relative "
                           "topics are resolved against it)")
    node_name: str = Field(default="humanfollow_bridge", description="node name shown by `ros2 node list`")
    qos_depth: int = Field(default=10, ge=1, le=1000, description="KEEP_LAST depth the bridge declares")
    qos_reliability: Reliability = Field(default="reliable", description="reliability of the bridge's "
                                         "publishers (cmd_vel is always sent reliably)")

    # --- out: humanfollow -> ROS --------------------------------------------------------------
    cmd_vel_topic: str = Field(default="cmd_vel", description="geometry_msgs/Twist (or TwistStamped) topic")
    cmd_vel_stamped: bool = Field(default=False, description="publish TwistStamped (Jazzy diff_drive_controller)")
    target_pose_topic: str = Field(default="dynamic_pose", description="geometry_msgs/PoseStamped of the "
                                   "person (Nav2 following)")
    tf_topic: str = Field(default="/tf", description="tf2_msgs/TFMessage: base_link -> target")
    diagnostics_topic: str = Field(default="/diagnostics", description="diagnostic_msgs/DiagnosticArray")
    rate_hz: float = Field(default=20.0, ge=5.0, le=200.0, description="cmd_vel heartbeat, Hz")
    silence_s: float = Field(default=0.3, gt=0.0, le=2.0, description="motion silent this long: "
                             "the bridge sends zeros")

    # --- in: ROS -> humanfollow ---------------------------------------------------------------
    odom_topic: str = Field(default="odom", description="nav_msgs/Odometry -> base/odom ('' = off)")
    slam_pose_topic: str = Field(default="pose", description="geometry_msgs/PoseWithCovarianceStamped "
                                 "(slam_toolbox 'pose', AMCL 'amcl_pose') -> slam/pose ('' = off)")
    colour_topic: str = Field(default="camera/color/image_raw", description="sensor_msgs/Image (rgb8, bgr8)")
    colour_compressed: bool = Field(default=False, description="the colour topic is a CompressedImage")
    depth_topic: str = Field(default="camera/aligned_depth_to_color/image_raw",
                             description="depth registered to colour, sensor_msgs/Image 16UC1 (mm) or 32FC1 (m)")
    camera_info_topic: str = Field(default="camera/color/camera_info", description="sensor_msgs/CameraInfo")
    pair_tolerance_s: float = Field(default=0.02, gt=0.0, le=0.5, description="colour and depth stamps "
                                    "this close make one frame")
    max_stamp_age_s: float = Field(default=1.0, gt=0.0, description="reject input stamped older than this "
                                   "(host wall clock; needs synchronised clocks)")

    # --- frames (REP-105) ---------------------------------------------------------------------
    base_frame: str = Field(default="base_link", description="robot body frame")
    odom_frame: str = Field(default="odom", description="odometry frame")
    map_frame: str = Field(default="map", description="map frame of the SLAM pose")
    target_frame: str = Field(default="target", description="TF child frame of the followed person")
    camera_frame: str = Field(default="camera_color_optical_frame", description="frame id of the RGBDFrame")
