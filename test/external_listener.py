# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""A plain ROS 2 subscriber that knows nothing of xdrr_ros: imports only rclpy and xdrr_msgs.

Waits for one xdrr_msgs/VertebraModelArray on xdrr/initial_models (reliable, transient local), prints it as
one JSON line on stdout and exits 0; exits 1 after the timeout (seconds, first argument, default 20).
"""
import json
import sys

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from xdrr_msgs.msg import VertebraModelArray


def main():
    timeout = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    rclpy.init()
    node = rclpy.create_node("external_listener")
    received = []
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(VertebraModelArray, "xdrr/initial_models", received.append, qos)
    try:
        deadline = node.get_clock().now().nanoseconds + int(timeout * 1e9)
        while rclpy.ok() and not received and node.get_clock().now().nanoseconds < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if not received:
            print(json.dumps({"error": "timeout"}), flush=True)
            return 1
        msg = received[0]
        print(json.dumps({
            "frame_id": msg.header.frame_id,
            "labels": [v.label for v in msg.vertebrae],
            "positions": [[v.pose.position.x, v.pose.position.y, v.pose.position.z] for v in msg.vertebrae],
            "orientations": [[v.pose.orientation.x, v.pose.orientation.y, v.pose.orientation.z,
                              v.pose.orientation.w] for v in msg.vertebrae],
            "scales": [v.scale for v in msg.vertebrae],
            "landmarks": [[[p.x, p.y, p.z] for p in v.landmarks] for v in msg.vertebrae],
        }), flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
