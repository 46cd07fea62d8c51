# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""A plain ROS 2 subscriber (the navigation-stack user): imports only rclpy and standard / xdrr messages.

Waits for one geometry_msgs/PoseArray on xdrr/vertebra_poses and one xdrr_msgs/VertebraRegistrationArray on
xdrr/registrations (reliable, volatile) and, when tf2_msgs is installed, one tf2_msgs/TFMessage on /tf;
prints them as one JSON line and exits 0; exits 1 after the timeout (seconds, first argument, default 60).
Prints "ready" once subscribed.
"""
import json
import sys

import rclpy
from geometry_msgs.msg import PoseArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from xdrr_msgs.msg import VertebraRegistrationArray

try:
    from tf2_msgs.msg import TFMessage
except ImportError:
    TFMessage = None


def main():
    timeout = float(sys.argv[1]) if len(sys.argv) > 1 else 60.0
    rclpy.init()
    node = rclpy.create_node("external_results_listener")
    got = {}
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(PoseArray, "xdrr/vertebra_poses", lambda m: got.setdefault("poses", m), qos)
    node.create_subscription(VertebraRegistrationArray, "xdrr/registrations", lambda m: got.setdefault("regs", m), qos)
    want = {"poses", "regs"}
    if TFMessage is not None:
        node.create_subscription(TFMessage, "/tf", lambda m: got.setdefault("tf", m), qos)
        want.add("tf")
    print("ready", flush=True)
    try:
        deadline = node.get_clock().now().nanoseconds + int(timeout * 1e9)
        while rclpy.ok() and not want <= set(got) and node.get_clock().now().nanoseconds < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if not want <= set(got):
            print(json.dumps({"error": "timeout", "got": sorted(got)}), flush=True)
            return 1
        poses, regs = got["poses"], got["regs"]
        out = {"frame_id": poses.header.frame_id,
               "positions": [[p.position.x, p.position.y, p.position.z] for p in poses.poses],
               "orientations": [[p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
                                for p in poses.poses],
               "labels": [r.label for r in regs.registrations], "status": [r.status for r in regs.registrations]}
        if "tf" in got:
            out["tf_children"] = [t.child_frame_id for t in got["tf"].transforms]
            out["tf_parents"] = [t.header.frame_id for t in got["tf"].transforms]
        print(json.dumps(out), flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
