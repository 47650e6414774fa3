"""``glovebox export ros2 RUN.mcap OUT/``: a recording as a ROS 2 bag (docs/ros2.md)."""

from __future__ import annotations

import argparse
import sys


def register(commands, bench) -> None:
    p = commands.add_parser("export", help="convert a recording for other tools (ros2: a ROS 2 bag)")
    formats = p.add_subparsers(dest="format", metavar="FORMAT")
    p.set_defaults(handler=lambda args: _missing(p))
    r = formats.add_parser(
        "ros2", help="a ROS 2 bag (rosbag2 directory, MCAP storage, CDR) for ros2 bag, rviz2, Foxglove, PlotJuggler",
        description="Write the recording as a new rosbag2 directory: joint states, TF (the URDF's frame tree and "
        "the camera frame), the robot description, the depth image, camera info and cloud, the objects and grasps "
        "as markers, and the trajectories sent to the robot. The recording itself is only read.",
        epilog="example:\n  glovebox export ros2 run.mcap run_ros2/ && ros2 bag info run_ros2/",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("recording", metavar="RUN.mcap", help="a closed glovebox recording")
    r.add_argument("out", metavar="OUT", help="the bag directory to create (must not exist, or be empty)")
    r.add_argument("--cloud-stride", type=int, default=None, metavar="PX",
                   help="use every PX-th pixel in u and v of a depth frame for its point cloud (default 2)")
    r.add_argument("--no-compress", action="store_true", help="leave the bag's MCAP chunks uncompressed "
                   "(default: zstd)")
    r.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    r.set_defaults(handler=run_ros2)


def _missing(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


def run_ros2(args: argparse.Namespace) -> int:
    from recordings.ros2_export import DEFAULT_CLOUD_STRIDE_PX, export_ros2

    stride = DEFAULT_CLOUD_STRIDE_PX if args.cloud_stride is None else args.cloud_stride
    report = export_ros2(args.recording, args.out, cloud_stride_px=stride, compress=not args.no_compress,
                         progress=not args.quiet)
    if not args.quiet:
        print(f"wrote {report.bag} (ROS 2 {report.distro} message definitions)")
        width = max((len(t) for t in report.messages), default=5)
        for topic, n in report.messages.items():
            print(f"  {topic.ljust(width)}  {n:>7}")
    if report.skipped:
        for key, n in report.skipped.items():
            print(f"glovebox export: {n} message(s) on {key} not converted: {report.reasons[key]}", file=sys.stderr)
        return 1
    return 0
