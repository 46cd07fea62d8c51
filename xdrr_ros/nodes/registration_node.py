# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``registration_node`` (managed): DRR patches + initial models -> registered vertebra poses.

Subscribes ``xdrr/drr_patches`` (``DrrPatchArray``, reliable) and ``xdrr/initial_models``
(``VertebraModelArray``, reliable + transient local). For every patch array it registers each vertebra onto
the middle channel of both views (core: ``registration.VertebraRegistrar``, CMA-ES on the mesh DRR: EGL
renderer on a GPU, the C rasteriser on CPU) in a background thread, so parameter and lifecycle services
stay responsive; ``workers`` > 1 spreads the vertebrae over that many worker processes (the same results as
one process; :mod:`.frame_registrar`). While a frame is being
registered only the newest waiting array is kept (:class:`~xdrr_ros.nodes.newest_only.NewestOnlyWorker`: an
older waiting one is superseded and counted). Warm start: the newest of the node's last usable result (OK /
LOW_CONFIDENCE, at most ``warm_start_max_age`` s older than the new pair) and the latest regularised spine
(``xdrr/spine``, at most ``spine_max_age`` s older; ``follow_spine``; :mod:`.spine_estimate`; of the same pair,
the spine) is the start of the next registration, with the intraoperative update's smaller search
(``warm_start_search``) at its last fitted shape (``spine.update.warm_search``, held fixed), as
``xdrr evaluate update`` starts from the last pipeline result.

Publishes (RELIABLE): ``xdrr/registrations`` (``VertebraRegistrationArray``, one per vertebra with a valid
patch pair, cranial -> caudal), ``xdrr/vertebra_poses`` (``geometry_msgs/PoseArray``: the usable fits only,
cranial -> caudal, local vertebra frame -> ``frame_id`` (default ``xray_world``), metres + quaternions; the
labels are in the registrations and the TF child frames), ``xdrr/vertebra_markers``
(``visualization_msgs/MarkerArray``: each vertebra's outer mesh, at its fitted shape, decimated to ``marker_faces`` as a
TRIANGLE_LIST, green OK / amber LOW_CONFIDENCE / red FAILED / grey SKIPPED) and ``/tf`` (``tf2_msgs/TFMessage``:
``frame_id`` -> ``<tf_prefix><label>`` for the usable fits; only when tf2_msgs is installed).
``/diagnostics`` stages: ``lifecycle``, ``input`` (an ERROR per rejected input naming it), ``registration``
(per-vertebra status and seconds, the frame's total), ``load`` (every patch array accounted for, see
:meth:`RegistrationNode.load_counts`).
"""
from __future__ import annotations

import math
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from geometry_msgs.msg import PoseArray
from rclpy.lifecycle import TransitionCallbackReturn
from visualization_msgs.msg import MarkerArray
from xdrr_msgs.msg import DrrPatchArray, SpineReconstruction, VertebraModelArray, VertebraRegistrationArray

from . import diagnostics as diag
from . import result_conversions as rc
from .conversions import DEFAULT_FRAME_ID, make_header, stamp_to_seconds
from .inputs import InputError, patch_array
from .model_library import SOURCES, MeshLibrary
from .newest_only import NewestOnlyWorker
from .node_base import ManagedNode, autostart, declare, declare_mesh_limit, lifecycle_state, run_node
from .qos import RESULT_DEPTH, latched_qos, result_qos
from .sequence_gaps import SequenceGaps
from .spine_estimate import SPINE_TOPIC, SpineEstimate, declare_follow_spine

VIEWS = ("pa", "lat")
PATCHES_TOPIC = "xdrr/drr_patches"
MODELS_TOPIC = "xdrr/initial_models"
OUT_TOPICS = {"registrations": "xdrr/registrations", "poses": "xdrr/vertebra_poses",
              "markers": "xdrr/vertebra_markers", "tf": "/tf"}
METRICS = ("NCC", "NGI", "NCC_GRAD", "NMI", "SSD")
CHOICES = {"metric": METRICS, "mode": ("rigid", "scale", "nonrigid"), "mesh_source": SOURCES,
           "warm_start_search": ("update", "full")}
USABLE = (0, 1)  # OK, LOW_CONFIDENCE


def _declare_parameters(node):
    from ..registration.optimiser import XRAY_WEIGHT

    declare(node, "autostart", True, "configure and activate at start-up")
    declare(node, "frame_id", DEFAULT_FRAME_ID, "world frame of the models and results")
    declare(node, "mesh_source", "auto", "where the vertebra meshes come from", choices=SOURCES)
    declare(node, "metric", "NCC", "similarity metric", choices=METRICS)
    declare(node, "mode", "rigid", "registration mode: rigid, scale, or nonrigid (pose, scale and the shape modes "
            "of each level's model, as xdrr evaluate pipeline; xdrr session uses it)", choices=CHOICES["mode"])
    declare(node, "shape_modes", 10, "nonrigid: shape modes of each level's shape model (MLS + PCA of the node's "
            "mesh, built when the models arrive)", 1, 50)
    declare(node, "shape_bound_sd", 1.0, "nonrigid: search bound of each shape coefficient, in SDs (the "
            "pipeline's, xdrr_ros.evaluation.pipeline.PIPELINE_SHAPE_BOUND_SD)", 0.0, 10.0)
    declare(node, "xray_weight", XRAY_WEIGHT, "weight of NCC on gradients against each patch's X-ray patch "
            "(DrrPatch xray_patch: the translator's publish_xray_patch), added to each view's score (the shipped "
            "failure calibrations were made with the default); 0 = the translated target alone", 0.0, 100.0)
    declare(node, "popsize", 10, "CMA-ES population size", 4, 200)
    declare(node, "translation_range", 0.005, "search range of each translation (m) about the start", 0.0, 0.1)
    declare(node, "rotation_range", math.radians(10.0), "search range of each rotation (rad) about the start",
            0.0, math.pi / 2)
    declare(node, "max_evaluations", 0, "cap on cost evaluations per vertebra (0 = the core's default)",
            0, 1000000)
    # 0 by default, as the pipeline: on translated patches the calibrated confidence stays low, so each restart
    # always runs; 2 restarts tripled the time for 0.08 mm (36 rigid fits on the validation variants'
    # translated patches, T4 / T8 / L1 / T6 / T10 / T12: 4.06 mm in 0.31 s against 3.98 mm in 0.92 s, 2026-12-15)
    declare(node, "restarts", 0, "extra runs while the confidence is low (raise it for DRR-quality patches)", 0, 10)
    declare(node, "seed", 0, "seed of the optimiser", 0, 2 ** 31 - 1)
    declare(node, "low_confidence", 0.9, "confidence below which a fit is LOW_CONFIDENCE", 0.0, 1.0)
    declare(node, "failed_confidence", 0.3, "confidence below which a fit is FAILED", 0.0, 1.0)
    declare(node, "confidence_calibration", "package",
            "calibrated failure detection, read at configure: 'package' (the shipped calibration), a JSON path, "
            "or '' (uncalibrated: OK when the NCC confidence reaches low_confidence)")
    declare(node, "workers", 2, "registration worker processes, each taking whole vertebrae (1: in this process); "
            "the results do not depend on it", 1, 32)
    declare(node, "warm_start", True, "start from the last usable result when it is recent")
    declare(node, "warm_start_max_age", 30.0, "a result older than this (s, by stamp) is not a warm start",
            0.0, 86400.0)
    declare(node, "warm_start_search", "update", "search of a warm-started vertebra: 'update' (the intraoperative "
            "update's smaller one, xdrr_ros.spine.update.warm_search: rigid at the last fitted shape, +-5 mm / "
            "+-4 deg, on 2 x 2 averaged patches) or 'full' (the parameters' own)", choices=CHOICES["warm_start_search"])
    declare(node, "marker_faces", 1500, "faces per vertebra marker (0 = no markers)", 0, 200000)
    declare(node, "tf_prefix", "vertebra_", "TF child frame of a vertebra: <tf_prefix><label>")
    declare(node, "max_patch_pixels", 1024 * 1024, "most pixels (width x height) of a DRR patch; a larger one "
            "is rejected before it is converted", 1, 2 ** 31 - 1)
    declare_mesh_limit(node)
    declare_follow_spine(node)


class RegistrationNode(ManagedNode):
    """Registers every vertebra of each DrrPatchArray; publishes results, poses, markers and TF."""

    choices = CHOICES

    def __init__(self, node_name: str = "registration_node", **kwargs):
        super().__init__(node_name, **kwargs)
        _declare_parameters(self)
        self.models, self.last_results, self.last_output, self._calibrations = None, {}, None, ()
        self.spine = SpineEstimate(self)
        self.frames_done = 0
        self._frames, self._job, self._gaps, self._arrays_rejected = None, None, None, 0
        self._subs, self._pubs, self._marker_meshes = [], {}, rc.MarkerMeshes()
        autostart(self)

    def check_parameters(self, new):
        """``failed_confidence`` must not exceed ``low_confidence``."""
        low, failed = (self.value_after(new, k) for k in ("low_confidence", "failed_confidence"))
        if low is not None and failed is not None and failed > low:
            return f"failed_confidence ({failed}) must be <= low_confidence ({low})"
        return None

    def _config(self):
        from ..registration import RegistrationConfig

        evals = int(self._p("max_evaluations"))
        return RegistrationConfig(
            mode=self._p("mode"), metric=self._p("metric"), popsize=int(self._p("popsize")),
            translation_range_mm=1000.0 * float(self._p("translation_range")),
            rotation_range_deg=math.degrees(float(self._p("rotation_range"))),
            max_evaluations=evals or None, restarts=int(self._p("restarts")), seed=int(self._p("seed")),
            low_confidence=float(self._p("low_confidence")), failed_confidence=float(self._p("failed_confidence")),
            shape_bound_sd=float(self._p("shape_bound_sd")), calibration=self._calibrations,
            auxiliary_weight=float(self._p("xray_weight")))

    def _shape_modes(self):
        return int(self._p("shape_modes")) if self._p("mode") == "nonrigid" else 0

    # --- lifecycle ------------------------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        """Create the registrar (renderer), its worker threads, the publishers and subscriptions."""
        from ..registration.calibration import SHIPPED_CALIBRATIONS, load_calibration

        t0 = time.perf_counter()
        try:
            source = self._p("confidence_calibration")
            # each fit is judged by the one for its mode (a nonrigid frame's rigid warm starts by the rigid one)
            self._calibrations = (tuple(load_calibration(mode=m) for m in SHIPPED_CALIBRATIONS) if source == "package"
                                  else (load_calibration(source),) if source else ())
            self._frames = FrameRegistrarFactory.make(self._config(), int(self._p("workers")))
        except Exception as e:  # noqa: BLE001 - a renderer that cannot start is a configure failure
            self.get_logger().error(f"configure failed: {e}")
            self.diagnostics.set(diag.ERROR, f"configure failed: {e}", stage="lifecycle")
            return TransitionCallbackReturn.FAILURE
        self._library = MeshLibrary(self._p("mesh_source"))
        self._library.preload()  # the CT meshes: heavy start-up belongs to configure
        self._job = ThreadPoolExecutor(1, thread_name_prefix="xdrr_frame")
        if self._p("mesh_source") == "phantom_ct":   # the meshes are known: start the registrar (workers) now
            from ..anatomy.vertebra import VertebraModel
            from ..phantom.models import ct_vertebra_models

            self._frames.set_shape_modes(self._shape_modes())
            self._frames.set_models({lv: VertebraModel(lv, self._library.mesh(lv), m.landmarks_local, m.pose)
                                     for lv, m in ct_vertebra_models().items()})
            self._job.submit(self._frames.prepare)
        self._worker = NewestOnlyWorker(lambda frame: self._register(*frame), self._job.submit, self._frame_failed)
        self._gaps, self._arrays_rejected = SequenceGaps(), 0
        q = result_qos()
        self._pubs = {"registrations": self.create_lifecycle_publisher(VertebraRegistrationArray,
                                                                       OUT_TOPICS["registrations"], q),
                      "poses": self.create_lifecycle_publisher(PoseArray, OUT_TOPICS["poses"], q),
                      "markers": self.create_lifecycle_publisher(MarkerArray, OUT_TOPICS["markers"], q)}
        if rc.TFMessage is not None:
            self._pubs["tf"] = self.create_lifecycle_publisher(rc.TFMessage, OUT_TOPICS["tf"], q)
        else:
            self.get_logger().warning("tf2_msgs is not installed: no /tf (run tools/setup_env.sh)")
        self._subs = [self.create_subscription(DrrPatchArray, PATCHES_TOPIC, self._on_patches, result_qos()),
                      self.create_subscription(VertebraModelArray, MODELS_TOPIC, self._on_models, latched_qos()),
                      self.create_subscription(SpineReconstruction, SPINE_TOPIC, self.spine.take,
                                               result_qos())]
        self.diagnostics.set(diag.OK, "configured", {"configure_s": f"{time.perf_counter() - t0:.3f}",
                                                     "workers": self._frames.workers}, stage="lifecycle")
        return TransitionCallbackReturn.SUCCESS

    def close(self):
        """Wait for the frame under way, stop the threads, destroy publishers and subscriptions."""
        if self._job is not None:
            self._job.shutdown(wait=True, cancel_futures=True)
            self._job, self._worker = None, None
        if self._frames is not None:
            self._frames.close()
            self._frames = None
        for s in self._subs:
            self.destroy_subscription(s)
        for p in self._pubs.values():
            self.destroy_lifecycle_publisher(p)
        self._subs, self._pubs = [], {}

    # --- inputs ---------------------------------------------------------------------------------------------
    def _models_changed(self, models, new_initialisation):
        if new_initialisation:   # start over from them: no warm start from before
            self.last_results.clear()
            self.spine.reset()
        self._frames.set_shape_modes(self._shape_modes())
        self._frames.set_models(models)
        if self._job is not None:  # add them to the job thread's renderer before the first pair
            self._job.submit(self._frames.prepare)

    def _on_patches(self, msg, info):
        if self._worker is None:
            return None
        self._gaps.add(info.get("publication_sequence_number"))
        frame = self._checked_frame(msg)
        if frame is None:
            self._arrays_rejected += 1
        elif self._worker.offer(frame):
            self.get_logger().warning("registration busy: an older waiting patch array is dropped")
        return None

    def _checked_frame(self, msg):
        """(header, {label: patches}) of the valid vertebrae of a patch array, or None (reported)."""
        if lifecycle_state(self) != "active":
            return None
        if not self.models:
            return self._reject(f"patch array dropped: no initial models received on {MODELS_TOPIC}", MODELS_TOPIC)
        try:
            pairs, rejected = patch_array(msg, PATCHES_TOPIC, VIEWS, int(self._p("max_patch_pixels")))
        except InputError as e:
            return self._reject(str(e), e.topic)
        for label in [k for k in pairs if k not in self.models]:
            rejected.append(f"{PATCHES_TOPIC}: {label}: no initial model for this vertebra")
            del pairs[label]
        for reason in rejected:
            self._reject(reason, PATCHES_TOPIC)
        return (msg.header, pairs) if pairs else None

    def _frame_failed(self, frame, error):
        # a failing frame must not stop the node: reported, the waiting one goes on
        self.get_logger().error(f"registration of a frame failed: {error!r}")
        self.diagnostics.set(diag.ERROR, f"registration failed: {error!r}", stage="registration")

    def load_counts(self):
        """Every patch array (one per X-ray pair): ``pairs_seen`` (arrays the translator sent since the first
        one received) = ``pairs_done`` (registered) + ``dropped_pairs`` + ``in_flight``; the drops: lost below
        the application (sequence gaps), rejected (no valid vertebra, no models, inactive), superseded while a
        frame was being registered (at most ``frames_waiting_bound`` waits), failed."""
        if self._worker is None:
            return None
        dropped = {"lost_dds": self._gaps.lost, "rejected": self._arrays_rejected}
        return {**self._pair_counts(self._gaps.published, dropped, "frames", RESULT_DEPTH),
                "arrays_received": self._gaps.received}

    # --- work (job thread) ----------------------------------------------------------------------------------
    def _start_of(self, label, stamp):
        """(start pose, its shape coefficients, where it came from: 'initial', 'registration' or 'spine') of
        ``label``'s next fit."""
        initial = (self.models[label].pose, np.zeros(0), "initial")
        if not self._p("warm_start"):
            return initial
        starts = []   # (stamp, preference, pose, shape, source): the newest wins, of the same pair the spine
        last = self.last_results.get(label)
        if (last is not None and last[1].status in USABLE
                and 0.0 <= stamp - last[0] <= float(self._p("warm_start_max_age"))):
            starts.append((last[0], 0, last[1].pose, last[1].shape_coefficients, "registration"))
        spine = self.spine.for_pair(stamp)
        if label in spine:
            starts.append((self.spine.stamp, 1, spine[label].pose, spine[label].shape_coefficients, "spine"))
        return max(starts, key=lambda s: s[:2])[2:] if starts else initial

    def _warm_overrides(self, shapes):
        """{label: RegistrationConfig overrides} of the warm-started vertebrae (``shapes`` {label: their last
        shape coefficients}): the update's search at the last fitted shape, with the level's shape model
        (nonrigid mode; call after the registrar is prepared); coefficients beyond its modes are dropped (the
        PCA's modes come in order: a start from before ``shape_modes`` was lowered keeps its main modes)."""
        from ..spine.update import warm_search

        if self._p("warm_start_search") != "update":
            return {}
        out = {}
        for lb, u in shapes.items():
            model = self._frames.shape_model(lb)
            out[lb] = warm_search(np.ravel(u)[:model.n_modes] if model is not None else ())
        return out

    def _register(self, header, pairs):
        t0 = time.perf_counter()
        stamp = stamp_to_seconds(header.stamp)
        jobs, sources, shapes, xray = {}, {}, {}, {}
        for label, patches in pairs.items():
            pose, shape, sources[label] = self._start_of(label, stamp)
            if sources[label] != "initial":
                shapes[label] = shape
            jobs[label] = ([p.patch_view() for p in patches], np.stack([p.image[1] for p in patches]), pose)
        # the current parameters apply to every frame (changed ones take effect at the next pair)
        overrides = {k: v for k, v in vars(self._config()).items() if k != "coarse_faces"}
        if overrides["auxiliary_weight"] > 0:   # the X-ray patches travel to the workers only when weighed
            xray = {lb: np.stack([p.xray_patch for p in ps]) for lb, ps in pairs.items()
                    if all(p.xray_patch is not None for p in ps)}
            if len(xray) < len(jobs):
                self.get_logger().warning(f"xray_weight > 0 but {len(jobs) - len(xray)} of {len(jobs)} vertebrae "
                                          "came without X-ray patches (translator publish_xray_patch): those "
                                          "register on the translated target alone")
        warm = list(shapes)
        self._frames.set_shape_modes(self._shape_modes())   # the mode may have changed since the models came
        self._frames.prepare()
        results = self._frames.register_frame(jobs, self._warm_overrides(shapes), xray, **overrides)
        for label, res in results.items():
            self.last_results[label] = (stamp, res)
        out_header = make_header(self._p("frame_id"), header.stamp)
        markers_s = self._publish(out_header, results)
        total = time.perf_counter() - t0 - markers_s     # to the results' publication
        self.frames_done += 1
        worst = max((int(r.status) for r in results.values()), default=0)
        level = diag.OK if worst == 0 else (diag.WARN if worst == 1 else diag.ERROR)
        values = {f"{k}": f"{r.status.name} conf {r.confidence:.3f} {r.wall_time_s:.2f} s"
                  for k, r in results.items()}
        values.update({"frame_s": f"{total:.3f}", "markers_s": f"{markers_s:.3f}", "stamp": f"{stamp:.3f}",
                       "warm_started": " ".join(warm), "with_xray_target": " ".join(xray),
                       **{f"started_from_{k}": " ".join(lb for lb in sources if sources[lb] == k)
                          for k in set(sources.values())},
                       "frames": self.frames_done})
        self.diagnostics.set(level, f"{len(results)} vertebrae registered in {total:.2f} s", values,
                             stage="registration")

    def _publish(self, header, results):
        """Publish the results, then the markers -> seconds spent on the markers."""
        if lifecycle_state(self) != "active":
            return 0.0
        regs = {k: rc.registration_to_msg(k, r, self._frames.landmarks(k), header, VIEWS) for k, r in results.items()}
        usable = {k: r.pose for k, r in results.items() if int(r.status) in USABLE}
        msgs = {"registrations": rc.registrations_to_array_msg(regs, header),
                "poses": rc.poses_to_pose_array(usable, header)}
        if "tf" in self._pubs:
            msgs["tf"] = rc.poses_to_tf_message(usable, header, self._p("tf_prefix"))
        for key, m in msgs.items():
            self._pubs[key].publish(m)
        t = time.perf_counter()
        if int(self._p("marker_faces")) > 0:   # after the results: 14 markers take ~0.2 s to build
            msgs["markers"] = self._markers(header, results)
            self._pubs["markers"].publish(msgs["markers"])
        self.last_output = msgs
        return time.perf_counter() - t

    def _markers(self, header, results):
        from ..anatomy.labels import level_index

        faces = int(self._p("marker_faces"))
        markers = []
        for k, r in results.items():   # the fitted shape (non-rigid fits, warm starts at a fitted shape)
            small = self._marker_meshes.get(k, self._frames.mesh(k), faces, self._frames.shape_model(k),
                                            r.shape_coefficients)
            markers.append(rc.mesh_marker(k, level_index(k), r.pose, small.outer, small.faces, int(r.status), header))
        return rc.markers_to_array(markers, header)


class FrameRegistrarFactory:
    """Builds the core frame registrar (a seam for tests)."""

    @staticmethod
    def make(config, workers):
        """A :class:`~xdrr_ros.nodes.frame_registrar.FrameRegistrar`."""
        from .frame_registrar import FrameRegistrar

        return FrameRegistrar(config, workers)


def main(args=None):
    """Console script ``registration_node``."""
    return run_node(RegistrationNode, args, threads=2)


if __name__ == "__main__":
    sys.exit(main())
