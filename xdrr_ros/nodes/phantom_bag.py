# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr bag phantom``: writes a phantom session as a rosbag2-compatible MCAP bag (the bundled ``bags/``).

The session: a seeded scoliotic variant of the real CT (``phantom.variants.make_variant``, anatomical shape
variation 1.0) seen by its biplanar C-arm; ``pairs`` X-ray pairs, the first 1 s after the start, then one
``period`` apart (long enough, by default, for the first result to reach the nodes). Pair k > 0 is a new
exposure after the patient moved a little (``make_variant(..., motion_seed=k)``: the same anatomy and C-arm,
:func:`~xdrr_ros.phantom.variants.patient_motion`), the intraoperative update the registration warm-starts on;
``--repeat-exposure`` repeats the first exposure instead (no motion: cheaper, for load and timing runs).
Per pair:

- ``/xray/{pa,lat}/image`` (``sensor_msgs/Image`` mono16, bone bright; the simulator's display image) and
  ``/xray/{pa,lat}/camera_info`` (``CameraInfo``: ``p`` = the view's world (m) -> pixel projection), QoS
  :func:`~xdrr_ros.nodes.qos.xray_qos`;
- ``/xdrr/ground_truth`` (``VertebraModelArray``, latched): the true poses and landmarks of that exposure (for
  evaluation), stamped like the pair, written just before it; a pair's truth is the latest one stamped at or
  before it (the first is stamped at the start);

and once, at the start, the pipeline's initialisation (``xdrr evaluate pipeline``'s): ``/xdrr/body_centres``
(``geometry_msgs/PoseArray``, metres, T1-L2, the spine node's default ``levels``): the first exposure's true
body centres + N(0, 2 mm) per axis (``spine.simulate_centre_detections``, seeded), as a detector would send
them; ``/xdrr/initial_models`` (``VertebraModelArray``, latched): what the spine node makes of them (the
levels' mean shapes at the initial spine's poses; it publishes the same when it runs), so that the bag also
drives the translator and the registration without it.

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
    parser.add_argument("--period", type=check.real(0.001, 3600.0), default=15.0,
                        help="seconds between pairs (default 15: the first pair's spine is out before the next)")
    parser.add_argument("--out", type=check.output_dir, default="bags/phantom_seed7", help="bag folder to create")
    parser.add_argument("--repeat-exposure", action="store_true",
                        help="every pair repeats the first exposure (default: the patient moves between pairs)")


def _refuse_training_seed(seed):
    from ..translation.dataset import TRAIN_SEED_POOL, VALIDATION_SEEDS

    if seed in TRAIN_SEED_POOL or seed in VALIDATION_SEEDS:
        raise check.UsageError(f"argument --seed: {seed} is a translator training/validation variant; choose another")


def _initialisation(case, seed):
    """(simulated body-centre detections {label: (3,) mm}, the spine node's initial models of them)."""
    from ..spine import simulate_centre_detections
    from .spine_model_node import DEFAULT_LEVELS, SpineCore

    centres = simulate_centre_detections({lv: case.models[lv] for lv in DEFAULT_LEVELS}, seed=seed)
    return centres, SpineCore().initial_models(centres)


def _centres_msg(centres, header):
    from .result_conversions import poses_to_pose_array

    poses = {}
    for lv, c in centres.items():
        poses[lv] = np.eye(4)
        poses[lv][:3, 3] = c
    return poses_to_pose_array(poses, header)


def _topics(w):
    from .qos import latched_qos, result_qos, xray_qos

    for v in ("pa", "lat"):
        w.add_topic(f"/xray/{v}/image", "sensor_msgs/msg/Image", [xray_qos()])
        w.add_topic(f"/xray/{v}/camera_info", "sensor_msgs/msg/CameraInfo", [xray_qos()])
    w.add_topic("/xdrr/body_centres", "geometry_msgs/msg/PoseArray", [result_qos()])
    w.add_topic("/xdrr/initial_models", "xdrr_msgs/msg/VertebraModelArray", [latched_qos()])
    w.add_topic("/xdrr/ground_truth", "xdrr_msgs/msg/VertebraModelArray", [latched_qos()])


def _truth_msg(case, header):
    from ..anatomy.vertebra import VertebraModel
    from .conversions import vertebrae_to_array_msg

    return vertebrae_to_array_msg([VertebraModel(lv, None, m.landmarks_local, m.pose) for lv, m in case.models.items()],
                                  header)


def _exposure(seed, cobb, motion_seed):
    """(case, {view: XRayImage}) of one exposure of the session's patient."""
    from ..phantom.variants import make_variant
    from ..phantom.xray import hu_to_mu, simulate_biplanar

    case = make_variant(seed=seed, cobb_deg=cobb, shape_variation=1.0, motion_seed=motion_seed)
    views = {n: case.views[n] for n in ("pa", "lat")}
    return case, simulate_biplanar(hu_to_mu(case.hu), case.affine, views, seed=seed)


def write_bag(out, seed=7, cobb=35.0, pairs=2, period=15.0, repeat_exposure=False):
    """Simulate the case and write the bag; returns (the closed BagWriter, the first exposure's case)."""
    from rclpy.serialization import serialize_message

    from .conversions import array_to_image_msg, make_header, projection_to_camera_info, vertebrae_to_array_msg
    from .mcap_bag import BagWriter

    _refuse_training_seed(seed)
    case, xrays = _exposure(seed, cobb, None)
    first_case = case
    w = BagWriter(out)
    _topics(w)
    start = make_header("xray_world", T0_NS / 1e9)
    centres, initial = _initialisation(case, seed)
    w.write("/xdrr/body_centres", serialize_message(_centres_msg(centres, start)), T0_NS)
    w.write("/xdrr/initial_models", serialize_message(vertebrae_to_array_msg(initial.values(), start)), T0_NS)
    w.write("/xdrr/ground_truth", serialize_message(_truth_msg(case, start)), T0_NS)
    for k in range(pairs):
        t_ns = T0_NS + int((1.0 + k * period) * 1e9)
        header = make_header("xray_world", t_ns / 1e9)
        if k > 0 and not repeat_exposure:
            case, xrays = _exposure(seed, cobb, k)
            w.write("/xdrr/ground_truth", serialize_message(_truth_msg(case, header)), t_ns)
        for v in ("pa", "lat"):
            image = np.round(np.clip(xrays[v].display, 0, 1) * 65535).astype(np.uint16)
            w.write(f"/xray/{v}/image", serialize_message(array_to_image_msg(image, header, "mono16")), t_ns)
            w.write(f"/xray/{v}/camera_info", serialize_message(projection_to_camera_info(case.views[v], header)),
                    t_ns)
    w.close()
    return w, first_case


def run(args):
    """``xdrr bag phantom``."""
    w, case = write_bag(pathlib.Path(args.out), args.seed, args.cobb, args.pairs, args.period, args.repeat_exposure)
    size = w.path.stat().st_size
    kind = "repeated exposures" if args.repeat_exposure else "the patient moving between them"
    print(f"wrote {w.path} ({size / 1e6:.2f} MB, {w.message_count} messages, {args.pairs} X-ray pairs, {kind}, "
          f"vertebrae {', '.join(case.models)}; seed {args.seed}, Cobb {args.cobb} deg)")
    return 0
