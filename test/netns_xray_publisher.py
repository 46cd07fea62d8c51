# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""A plain ROS 2 X-ray source that knows nothing of xdrr_ros (rclpy + sensor_msgs only): the "intruder" of
test/test_network_exposure.py, run in another network namespace (or the translator's own, as the control).

Publishes complete biplanar sets (``xray/{pa,lat}/image`` 32FC1 64x64 + ``camera_info`` with a pinhole P, one
stamp per set) every 0.2 s for the given seconds (first argument, default 8), spinning between sets, then
prints one JSON line: sets sent, the most subscriptions matched on ``xray/pa/image``, and the node names and
topics this participant discovered. The stamps are the wall clock, as a real source's are: a later run's sets
are newer than an earlier run's, so a translator that took those does not drop these as stale (with stamps
counted from 1001 in every run, the positive control of the test failed whenever the translator had taken more
sets in the run before).
"""
import json
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image

SIZE = 64


def _messages(view, stamp_ns):
    image = Image(height=SIZE, width=SIZE, encoding="32FC1", step=4 * SIZE, data=bytes(4 * SIZE * SIZE))
    info = CameraInfo(height=SIZE, width=SIZE)
    f, c = 200.0, 0.5 * (SIZE - 1)
    info.p = [f, 0.0, c, 0.0, 0.0, f, c, 0.0, 0.0, 0.0, 1.0, 1.0]  # P acts on metres: the source 1 m away
    for m in (image, info):
        m.header.frame_id = "xray_world"
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return image, info


def main():
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 8.0
    rclpy.init()
    node = rclpy.create_node("netns_xray_publisher")
    qos = QoSProfile(depth=2, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {(v, k): node.create_publisher(Image if k == "image" else CameraInfo, f"xray/{v}/{k}", qos)
            for v in ("pa", "lat") for k in ("image", "camera_info")}
    sent, matched, nodes, topics = 0, 0, set(), set()
    try:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            sent += 1
            stamp_ns = time.time_ns()
            for v in ("pa", "lat"):
                image, info = _messages(v, stamp_ns)
                pubs[(v, "camera_info")].publish(info)
                pubs[(v, "image")].publish(image)
            rclpy.spin_once(node, timeout_sec=0.2)
            matched = max(matched, pubs[("pa", "image")].get_subscription_count())
            nodes |= set(node.get_node_names())
            topics |= {name for name, _ in node.get_topic_names_and_types()}
        print(json.dumps({"sent": sent, "matched": matched, "nodes": sorted(nodes), "topics": sorted(topics)}),
              flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
