# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr bag phantom``: writes a phantom session as a rosbag2-compatible MCAP bag (the bundled ``bags/``).

The session: a seeded scoliotic variant of the real CT (``phantom.variants.make_variant``, anatomical shape
variation 1.0) seen by its biplanar C-arm; ``pairs`` X-ray pairs one ``period`` apart (the same exposure
repeated: the intraoperative update the registration warm-starts on), each as

- ``/xray/{pa,lat}/image`` (``sensor_msgs/Image`` mono16, bone bright; the simulator's display image) and
  ``/xray/{pa,lat}/camera_info`` (``CameraInfo``: ``p`` = the view's world (m) -> pixel projection), QoS
  :func:`~xdrr_ros.nodes.qos.xray_qos`;
- ``/xdrr/initial_models`` (``VertebraModelArray``, latched): the ground truth displaced by seeded errors
  (U[-5, 5] mm, U[-10, 10] deg per axis, as ``xdrr demo``), at the start;
- ``/xdrr/ground_truth`` (``VertebraModelArray``, latched): the true poses and landmarks (for evaluation).

The messages are written through the recorder's :class:`~xdrr_ros.nodes.mcap_bag.BagWriter`, log time =
stamp. Seeds of the translator's training and validation variants are refused.
"""
from __future__ import annotations

import pathlib

import numpy as np

from .. import cli_args as check

T0_NS = 1_000_000_000_000_000_000  # 2001-09-09: a fixed, recognisable start time


def add_arguments(parser):
    """``xdrr bag phantom`` arguments."""
    parser.add_argument("--seed", type=check.integer(0, 2 ** 32 - 1), default=7,
                        help="variant seed (default 7, the demo's)")
    parser.add_argument("--cobb", type=check.real(-90.0, 90.0), default=35.0, help="Cobb angle, degrees")
    parser.add_argument("--pairs", type=check.integer(1, 1000), default=2, help="number of X-ray pairs")
    parser.add_argument("--period", type=check.real(0.001, 3600.0), default=1.0, help="seconds between pairs")
    parser.add_argument("--out", type=check.output_dir, default="bags/phantom_seed7", help="bag folder to create")


def _refuse_training_seed(seed):
    from ..translation.dataset import TRAIN_SEED_POOL, VALIDATION_SEEDS

    if seed in TRAIN_SEED_POOL or seed in VALIDATION_SEEDS:
        raise check.UsageError(f"argument --seed: {seed} is a translator training/validation variant; choose another")


def _models(case, seed):
    from ..anatomy.vertebra import VertebraModel
    from ..evaluation.errors import random_starts
    from ..geometry.pose import pose_vector_to_matrix

    levels = list(case.models)
    starts = random_starts(len(levels), seed)
    return {lv: VertebraModel(lv, None, case.models[lv].landmarks_local,
                              case.models[lv].pose @ pose_vector_to_matrix(starts[k])) for k, lv in enumerate(levels)}


def _topics(w):
    from .qos import latched_qos, xray_qos

    for v in ("pa", "lat"):
        w.add_topic(f"/xray/{v}/image", "sensor_msgs/msg/Image", [xray_qos()])
        w.add_topic(f"/xray/{v}/camera_info", "sensor_msgs/msg/CameraInfo", [xray_qos()])
    w.add_topic("/xdrr/initial_models", "xdrr_msgs/msg/VertebraModelArray", [latched_qos()])
    w.add_topic("/xdrr/ground_truth", "xdrr_msgs/msg/VertebraModelArray", [latched_qos()])


def write_bag(out, seed=7, cobb=35.0, pairs=2, period=1.0):
    """Simulate the case and write the bag; returns the BagWriter (closed)."""
    from rclpy.serialization import serialize_message

    from ..anatomy.vertebra import VertebraModel
    from ..phantom.variants import make_variant
    from ..phantom.xray import hu_to_mu, simulate_biplanar
    from .conversions import array_to_image_msg, make_header, projection_to_camera_info, vertebrae_to_array_msg
    from .mcap_bag import BagWriter

    _refuse_training_seed(seed)
    case = make_variant(seed=seed, cobb_deg=cobb, shape_variation=1.0)
    views = {n: case.views[n] for n in ("pa", "lat")}
    xrays = simulate_biplanar(hu_to_mu(case.hu), case.affine, views, seed=seed)
    w = BagWriter(out)
    _topics(w)
    start = make_header("xray_world", T0_NS / 1e9)
    truth = [VertebraModel(lv, None, m.landmarks_local, m.pose) for lv, m in case.models.items()]
    initial = vertebrae_to_array_msg(_models(case, seed).values(), start)
    w.write("/xdrr/initial_models", serialize_message(initial), T0_NS)
    w.write("/xdrr/ground_truth", serialize_message(vertebrae_to_array_msg(truth, start)), T0_NS)
    for k in range(pairs):
        t_ns = T0_NS + int((k + 1) * period * 1e9)
        for v in ("pa", "lat"):
            header = make_header("xray_world", t_ns / 1e9)
            image = np.round(np.clip(xrays[v].display, 0, 1) * 65535).astype(np.uint16)
            w.write(f"/xray/{v}/image", serialize_message(array_to_image_msg(image, header, "mono16")), t_ns)
            w.write(f"/xray/{v}/camera_info", serialize_message(projection_to_camera_info(views[v], header)), t_ns)
    w.close()
    return w, case


def run(args):
    """``xdrr bag phantom``."""
    w, case = write_bag(pathlib.Path(args.out), args.seed, args.cobb, args.pairs, args.period)
    size = w.path.stat().st_size
    print(f"wrote {w.path} ({size / 1e6:.2f} MB, {w.message_count} messages, {args.pairs} X-ray pairs, "
          f"vertebrae {', '.join(case.models)}; seed {args.seed}, Cobb {args.cobb} deg)")
    return 0
