"""Command-line flags for the camera model (intrinsics + mount), shared by motion, pose, report.

The tracker's ``TargetTrack`` carries pixels and depth but not the camera model, and reading it
from ``RGBDFrame`` would mean subscribing to the heaviest topic for four numbers; so the model
is a setting, with Kinect-like defaults that match the simulator's camera.
"""

from __future__ import annotations

import argparse
import math

from shared.geometry import CameraMount, kinect_intrinsics
from shared.schemas import CameraIntrinsics


def add_camera_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--fx --fy --cx --cy --width --height --camera-height --camera-pitch-deg ...``."""
    k, m = kinect_intrinsics(), CameraMount()
    group = parser.add_argument_group("camera", "pinhole intrinsics of the colour image and the camera mount")
    group.add_argument("--fx", type=float, default=k.fx, help="focal length x, px (default %(default)s)")
    group.add_argument("--fy", type=float, default=k.fy, help="focal length y, px (default %(default)s)")
    group.add_argument("--cx", type=float, default=k.cx, help="principal point x, px (default %(default)s)")
    group.add_argument("--cy", type=float, default=k.cy, help="principal point y, px (default %(default)s)")
    group.add_argument("--width", type=int, default=k.width, help="image width, px (default %(default)s)")
    group.add_argument("--height", type=int, default=k.height, help="image height, px (default %(default)s)")
    group.add_argument("--camera-height", type=float, default=m.height_m,
                       help="optical centre above the floor, m (default %(default)s)")
    group.add_argument("--camera-pitch-deg", type=float, default=math.degrees(m.pitch_rad),
                       help="downward tilt of the camera, degrees (default %(default)s)")
    group.add_argument("--camera-forward", type=float, default=m.forward_m,
                       help="camera ahead of the robot centre, m (default %(default)s)")
    group.add_argument("--camera-left", type=float, default=m.left_m,
                       help="camera left of the robot centre, m (default %(default)s)")


def camera_from_args(args: argparse.Namespace) -> tuple[CameraIntrinsics, CameraMount]:
    intrinsics = CameraIntrinsics(fx=args.fx, fy=args.fy, cx=args.cx, cy=args.cy,
                                  width=args.width, height=args.height)
    mount = CameraMount(height_m=args.camera_height, pitch_rad=math.radians(args.camera_pitch_deg),
                        forward_m=args.camera_forward, left_m=args.camera_left)
    return intrinsics, mount
