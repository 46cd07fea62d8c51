# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``initial_models_node``: publishes the initial vertebra models read from a vertebra JSON file.

Publishes ``xdrr/initial_models`` (xdrr_msgs/VertebraModelArray, reliable + transient local: late joiners
get it) and ``/diagnostics`` (diagnostic_msgs/DiagnosticArray: OK with the vertebra count, or ERROR with the
reason). Its parameters: ``vertebra_file`` (string), ``frame_id`` (string, default ``xray_world``),
``republish_period`` (double, s). A missing or invalid file is logged and reported as ERROR; the node keeps
running and retries whenever the parameters change or the republish period elapses.

    initial_models_node --ros-args -p vertebra_file:=gt.json
    initial_models_node --ros-args --params-file config/initial_models.yaml
"""
from __future__ import annotations

import sys

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from xdrr_msgs.msg import VertebraModelArray

from . import diagnostics, discovery
from .conversions import DEFAULT_FRAME_ID, MessageConversionError, vertebra_file_to_msg
from .qos import latched_qos

TOPIC = "xdrr/initial_models"


class InitialModelsNode(Node):
    """Reads ``vertebra_file`` and publishes it as a latched VertebraModelArray."""

    def __init__(self, node_name: str = "initial_models_node", **kwargs):
        super().__init__(node_name, **kwargs)
        self.declare_parameter("vertebra_file", "", ParameterDescriptor(
            description="vertebra JSON file (schema xdrr_ros/vertebrae/v1) holding the initial models; "
                        "pose_mm and landmarks_local_mm are used"))
        self.declare_parameter("frame_id", DEFAULT_FRAME_ID, ParameterDescriptor(
            description="world frame the models are published in; the file's frame_id must match"))
        self.declare_parameter("republish_period", 0.0, ParameterDescriptor(
            description="re-read and republish every this many seconds (0 = only at start-up and on "
                        "parameter changes; the topic is transient local)"))
        self.publisher = self.create_publisher(VertebraModelArray, TOPIC, latched_qos())
        self.diagnostics = diagnostics.DiagnosticsPublisher(self)
        self.last_message: VertebraModelArray | None = None
        self._timer = None
        self._configure_timer()
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.load_and_publish()

    # --- parameters ---------------------------------------------------------------------------------------
    def _validate_parameters(self, params):
        for p in params:
            if p.name == "republish_period" and (not isinstance(p.value, float) or p.value < 0):
                return SetParametersResult(successful=False, reason="republish_period must be a double >= 0")
            if p.name == "frame_id" and not p.value:
                return SetParametersResult(successful=False, reason="frame_id must not be empty")
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, params):
        names = {p.name for p in params}
        if "republish_period" in names:
            self._configure_timer()
        if names & {"vertebra_file", "frame_id"}:
            self.load_and_publish()

    def _configure_timer(self):
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        period = float(self.get_parameter("republish_period").value)
        if period > 0:
            self._timer = self.create_timer(period, self.load_and_publish)

    # --- work -----------------------------------------------------------------------------------------------
    def load_and_publish(self) -> bool:
        """Read the file and publish it; on failure log, report ERROR and return False (never raises for bad
        input)."""
        path = str(self.get_parameter("vertebra_file").value)
        frame_id = str(self.get_parameter("frame_id").value)
        if not path:
            return self._fail("parameter vertebra_file is not set", path)
        try:
            msg = vertebra_file_to_msg(path, frame_id=frame_id)
        except FileNotFoundError:
            return self._fail(f"vertebra file not found: {path}", path)
        except OSError as e:
            return self._fail(f"cannot read vertebra file {path}: {e}", path)
        except (MessageConversionError, ValueError) as e:
            return self._fail(str(e), path)
        self.publisher.publish(msg)
        self.last_message = msg
        labels = [v.label for v in msg.vertebrae]
        self.get_logger().info(f"published {len(labels)} initial vertebra models ({', '.join(labels)}) "
                               f"in frame {frame_id} from {path}")
        self.diagnostics.set(diagnostics.OK, f"{len(labels)} vertebrae published",
                             {"vertebra_file": path, "frame_id": frame_id, "vertebrae": " ".join(labels)})
        return True

    def _fail(self, reason: str, path: str) -> bool:
        self.get_logger().error(reason)
        self.diagnostics.set(diagnostics.ERROR, reason, {"vertebra_file": path})
        return False


def main(args=None):
    """Console script ``initial_models_node``."""
    discovery.init(args=args)
    node = None
    try:
        node = InitialModelsNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
