# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``spine_model_node`` (managed): body centres -> initial models; registrations -> the regularised spine.

Inputs:
- ``xdrr/body_centres`` (``geometry_msgs/PoseArray``, metres, ``frame_id``): 3D body centres, one per label
  of the ``levels`` parameter, in that order (orientations ignored);
- ``xdrr/body_centres_2d`` (``geometry_msgs/PointStamped``): body centres picked in the images (RViz /
  Foxglove publish-point tools), ``header.frame_id`` = the view (``pa`` or ``lat``), ``point.x, point.y`` =
  pixel u, v; the i-th pick of each view is ``levels[i]``; once both views hold every level the picks are
  triangulated through the views' calibrations (``xray/{pa,lat}/camera_info``) and cleared;
- ``xdrr/registrations`` (``VertebraRegistrationArray``).
Outputs (RELIABLE): ``xdrr/initial_models`` (``VertebraModelArray``, transient local), ``xdrr/spine``
(``SpineReconstruction``: the regularised vertebrae and the clinical measures, radians), ``xdrr/spine_poses``
(``PoseArray``, cranial -> caudal, ``frame_id``, metres + quaternions) and ``xdrr/spine_markers``
(``MarkerArray``: each vertebra at its fitted shape, green = kept, amber = corrected by the model).
``/diagnostics`` stages ``lifecycle``,
``input``, ``initialisation``, ``regularisation``.

The core it calls (issue 10, ``xdrr_ros.spine``) is reached through one small interface, :class:`SpineCore`:

    core.initial_models(centres {label: (3,) mm})            -> {label: VertebraModel (mean shape, pose)}
    core.centres_from_picks([view_pa, view_lat], picks {label: (uv_pa, uv_lat)}) -> {label: (3,) mm}
    core.regularise(models {label: VertebraModel}, quality {label: (status, NCC confidence)}, centres or None,
                    last or None)                            -> ({label: VertebraModel}, [corrected labels])

The body centres of the latest initialisation (3D or picked) go to the regularisation as a second
observation of each vertebra (``xdrr_ros.spine.regularisation``): a low-confidence registration is held near
its detection and its neighbours. A later pair (registrations stamped after the last spine, at most
``update_max_age`` s) is an intraoperative update: the patient may have moved since the detections, so instead
of them the last spine, moved by the global motion the new registrations show, is the second observation
(``xdrr_ros.spine.update.regularise_update``, the core call of ``xdrr evaluate update``). New centres start
over.
    core.clinical(poses {label: 4x4 mm})                     -> SpineReconstruction measure fields (rad)

Configure builds it (the template statistics: the heavy part) and fails with an ERROR diagnostic when the
spine package is not installed.
"""
from __future__ import annotations

import sys
import threading
import time

import numpy as np
from geometry_msgs.msg import PointStamped, PoseArray
from rclpy.lifecycle import TransitionCallbackReturn
from sensor_msgs.msg import CameraInfo
from visualization_msgs.msg import MarkerArray
from xdrr_msgs.msg import CobbAngle, SpineReconstruction, VertebraModelArray, VertebraRegistrationArray

from ..anatomy.labels import LEVELS
from ..text import shown
from . import diagnostics as diag
from . import result_conversions as rc
from .conversions import DEFAULT_FRAME_ID, make_header, msg_to_vertebra, stamp_to_seconds, vertebrae_to_array_msg
from .inputs import InputError, check_count, xray_view
from .model_library import MeshLibrary, MeshUnavailableError
from .node_base import ManagedNode, autostart, declare, lifecycle_state, run_node
from .qos import latched_qos, result_qos, xray_qos

DEFAULT_LEVELS = ["T1", "T2", "T3", "T4", "T5", "T6", "T7", "T8", "T9", "T10", "T11", "T12", "L1", "L2"]
VIEWS = ("pa", "lat")


def ncc_confidence(registration):
    """The NCC confidence a VertebraRegistration's regularisation weight is keyed on
    (:func:`xdrr_ros.spine.confidence_weight`): its worse view's similarity when the metric is NCC (the
    published confidence may be a calibrated probability), else the published confidence."""
    from ..registration.result import confidence_from_ncc

    if registration.metric.upper() == "NCC" and len(registration.similarity_per_view):
        return confidence_from_ncc(registration.similarity_per_view)
    return float(registration.confidence)


class SpineCore:
    """The adapter over ``xdrr_ros.spine`` (see the module doc); raises ImportError when it is missing."""

    def __init__(self):
        from ..phantom.models import ct_vertebra_models
        from ..spine import spine_statistics

        self.templates = ct_vertebra_models()
        self.stats = spine_statistics(self.templates)

    def initial_models(self, centres):
        """Initial models from body centres {label: (3,) mm}."""
        from ..spine import initial_models

        return initial_models(centres, self.stats, self.templates)

    def centres_from_picks(self, views, picks):
        """World body centres (mm) from picks in two views."""
        from ..spine import centres_from_picks

        return centres_from_picks(views, picks)[0]

    def regularise(self, models, quality, centres=None, last=None):
        """(regularised models, corrected labels); ``centres``: the body centres the models started from;
        ``last``: the last regularised spine {label: VertebraModel} of an earlier pair (an update)."""
        from ..spine import confidence_weight, regularise
        from ..spine.update import regularise_update

        weights = {k: confidence_weight(*q) for k, q in quality.items()}
        if last:
            res = regularise_update(self.stats, last, models, weights)
        else:
            res = regularise(self.stats, models, weights, centres=centres)
        return res.models, list(res.corrected)

    def clinical(self, poses):
        """The SpineReconstruction measure fields (radians)."""
        from ..spine import clinical_measures

        return clinical_measures(poses).message_fields()


class SpineModelNode(ManagedNode):
    """Initial models from body centres; the regularised spine and its measures from registrations."""

    core_factory = SpineCore  # a seam: tests and other cores replace it

    def __init__(self, node_name: str = "spine_model_node", **kwargs):
        super().__init__(node_name, **kwargs)
        declare(self, "autostart", True, "configure and activate at start-up")
        declare(self, "frame_id", DEFAULT_FRAME_ID, "world frame of centres, models and results")
        declare(self, "levels", DEFAULT_LEVELS, "labels of the body centres, cranial -> caudal, in input order")
        declare(self, "marker_faces", 1500, "faces per vertebra marker (0 = no markers)", 0, 200000)
        declare(self, "shape_modes", 10, "markers: shape modes of each level's shape model (the registration node's "
                "shape_modes: the models its fitted shape coefficients refer to), built at configure; 0: the levels' "
                "mean shapes", 0, 50)
        declare(self, "update_max_age", 30.0, "registrations stamped at most this much (s) after the last spine are "
                "an update: regularised with the last spine moved by the global motion, not the detections",
                0.0, 86400.0)
        self.core, self.last_spine, self._centres, self._last = None, None, None, None
        self._picks, self._views, self._subs, self._pubs = {v: [] for v in VIEWS}, {}, [], {}
        self._work_lock = threading.Lock()
        self._library, self._marker_meshes, self._shape_models = MeshLibrary("phantom_ct"), rc.MarkerMeshes(), {}
        autostart(self)

    def check_parameters(self, new):
        """``levels``: known labels, each once, at least one."""
        from ..anatomy.labels import UnknownVertebraError, level_index

        if "levels" not in new:
            return None
        levels = list(new["levels"] or [])
        try:
            for label in levels:
                level_index(label)
        except UnknownVertebraError as e:
            return f"levels: {e}"
        if not levels:
            return "levels must list at least one label"
        if len(set(levels)) != len(levels):
            return f"levels must list each label once, got {' '.join(levels)}"
        return None

    def on_configure(self, state) -> TransitionCallbackReturn:
        """Build the spine core (template statistics), publishers and subscriptions."""
        t0 = time.perf_counter()
        try:
            self.core = self.core_factory()
        except ImportError as e:
            self.get_logger().error(f"spine model core not available: {e}")
            self.diagnostics.set(diag.ERROR, f"configure failed: spine model core not available ({e})",
                                 stage="lifecycle")
            return TransitionCallbackReturn.FAILURE
        q = result_qos()
        self._pubs = {"models": self.create_lifecycle_publisher(VertebraModelArray, "xdrr/initial_models",
                                                                latched_qos()),
                      "spine": self.create_lifecycle_publisher(SpineReconstruction, "xdrr/spine", q),
                      "poses": self.create_lifecycle_publisher(PoseArray, "xdrr/spine_poses", q),
                      "markers": self.create_lifecycle_publisher(MarkerArray, "xdrr/spine_markers", q)}
        self._subs = [self.create_subscription(PoseArray, "xdrr/body_centres", self._on_centres, q),
                      self.create_subscription(PointStamped, "xdrr/body_centres_2d", self._on_pick, q),
                      self.create_subscription(VertebraRegistrationArray, "xdrr/registrations", self._on_regs, q)]
        for v in VIEWS:
            self._subs.append(self.create_subscription(CameraInfo, f"xray/{v}/camera_info",
                                                       lambda m, v=v: self._on_info(v, m), xray_qos()))
        self._prepare_meshes()
        self.diagnostics.set(diag.OK, "configured", {"configure_s": f"{time.perf_counter() - t0:.3f}"},
                             stage="lifecycle")
        return TransitionCallbackReturn.SUCCESS

    def _prepare_meshes(self):
        """Load the levels' meshes, build their shape models (as the registration node does, about 1 s for 14
        levels) and decimate their markers now, not at the first spine (several seconds in a process of its
        own: the CT's meshes, then the decimation, ``xdrr bench markers``)."""
        from ..anatomy.shape_model import level_shape_model
        from ..phantom.models import ct_vertebra_models

        self._library.preload()
        faces, n = int(self._p("marker_faces")), int(self._p("shape_modes"))
        if faces <= 0:
            return
        ct = ct_vertebra_models() if n else {}
        for label in self._p("levels"):
            try:
                mesh = self._library.mesh(label)
            except MeshUnavailableError:   # refused with its reason when its registration comes
                continue
            if label in ct:
                self._shape_models[label] = level_shape_model(label, mesh, ct[label].landmarks_local, n)
            self._marker_meshes.get(label, mesh, faces, self._shape_models.get(label))

    def close(self):
        """Drop the core, publishers and subscriptions (after the regularisation under way, if any)."""
        with self._work_lock:
            for s in self._subs:
                self.destroy_subscription(s)
            for p in self._pubs.values():
                self.destroy_lifecycle_publisher(p)
            self._subs, self._pubs, self.core = [], {}, None

    # --- initialisation -------------------------------------------------------------------------------------
    def _on_info(self, view, msg):
        try:
            self._views[view] = xray_view(msg, f"xray/{view}/camera_info")
        except InputError as e:
            self._reject(str(e), e.topic)

    def _on_centres(self, msg):
        levels = list(self._p("levels"))
        pts = np.zeros((0, 3))
        if len(msg.poses) == len(levels):  # the count first: no array built from an oversized message
            pts = np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses], float)
        if len(pts) != len(levels) or not np.all(np.isfinite(pts)):
            finite = bool(np.all(np.isfinite(pts)))
            return self._reject(f"xdrr/body_centres: {len(msg.poses)} centres (finite: {finite}), expected "
                                f"{len(levels)} finite ones for levels {' '.join(levels)}", "xdrr/body_centres")
        return self._initialise({lv: 1000.0 * pts[i] for i, lv in enumerate(levels)}, "3D centres")

    def _on_pick(self, msg):
        view = msg.header.frame_id
        uv = np.array([msg.point.x, msg.point.y], float)
        if view not in VIEWS or not np.all(np.isfinite(uv)):
            return self._reject(f"xdrr/body_centres_2d: pick in frame {shown(view)} (expected pa or lat) or not finite",
                                "xdrr/body_centres_2d")
        levels = list(self._p("levels"))
        self._picks[view] = (self._picks[view] + [uv])[-len(levels):]
        if all(len(self._picks[v]) == len(levels) for v in VIEWS):
            if any(v not in self._views for v in VIEWS):
                return self._reject("xdrr/body_centres_2d: no calibration (camera_info) for both views yet",
                                    "xdrr/body_centres_2d")
            picks = {lv: (self._picks["pa"][i], self._picks["lat"][i]) for i, lv in enumerate(levels)}
            self._picks = {v: [] for v in VIEWS}
            try:
                centres = self.core.centres_from_picks([self._views[v] for v in VIEWS], picks)
            except ValueError as e:
                return self._reject(f"xdrr/body_centres_2d: triangulation failed: {e}", "xdrr/body_centres_2d")
            return self._initialise(centres, "picked centres")
        return None

    def _initialise(self, centres, source):
        t0 = time.perf_counter()
        try:
            models = self.core.initial_models(centres)
        except ValueError as e:
            return self._reject(f"initialisation from {source} failed: {e}", "xdrr/body_centres")
        self._centres, self._last = centres, None   # a new initialisation starts over
        if lifecycle_state(self) == "active":
            self._pubs["models"].publish(vertebrae_to_array_msg(models.values(), make_header(self._p("frame_id"))))
        self.diagnostics.set(diag.OK, f"{len(models)} initial models from {source}",
                             {"initialisation_s": f"{time.perf_counter() - t0:.3f}"}, stage="initialisation")
        return None

    # --- regularisation -------------------------------------------------------------------------------------
    def _on_regs(self, msg):
        with self._work_lock:  # close() (another thread at shutdown) waits for it
            if self.core is None or lifecycle_state(self) != "active":
                return None
            return self._regularise(msg)

    def _regularise(self, msg):
        try:
            check_count(len(msg.registrations), len(LEVELS), "xdrr/registrations", "registration")
        except InputError as e:
            return self._reject(str(e), e.topic)
        models, quality = {}, {}
        for r in msg.registrations:
            try:
                models[r.label] = msg_to_vertebra(r.fitted, mesh=self._library.mesh(r.label))
            except (ValueError, LookupError) as e:
                self._reject(f"xdrr/registrations: {shown(r.label, quoted=False)}: {e}", "xdrr/registrations")
                continue
            quality[r.label] = (int(r.status), ncc_confidence(r))
        if not models:
            return self._reject("xdrr/registrations: no usable registration", "xdrr/registrations")
        t0 = time.perf_counter()
        stamp = stamp_to_seconds(msg.header.stamp)
        last = None
        if self._last is not None and 0.0 < stamp - self._last[0] <= float(self._p("update_max_age")):
            last = self._last[1]
        try:
            regularised, corrected = self.core.regularise(models, quality, None if last else self._centres, last)
            fields = self.core.clinical({k: m.pose for k, m in regularised.items()})
        except ValueError as e:
            return self._reject(f"regularisation failed: {e}", "xdrr/registrations")
        self._last = (stamp, regularised)
        self._publish(msg.header.stamp, regularised, corrected, fields)
        self.diagnostics.set(diag.OK, f"{len(regularised)} vertebrae regularised, {len(corrected)} corrected",
                             {"regularisation_s": f"{time.perf_counter() - t0:.3f}",
                              "observations": "last spine moved (update)" if last else
                              "body centres" if self._centres else "registrations only",
                              "corrected": " ".join(corrected)}, stage="regularisation")
        return None

    def _publish(self, stamp, models, corrected, fields):
        from ..anatomy.labels import level_index

        header = make_header(self._p("frame_id"), stamp)
        spine = SpineReconstruction(header=header)
        spine.vertebrae = list(vertebrae_to_array_msg(models.values(), header).vertebrae)
        spine.cobb_angles = [CobbAngle(angle=a, superior_end_vertebra=s, inferior_end_vertebra=i, plane=p)
                             for a, s, i, p in fields["cobb_angles"]]
        for key in ("kyphosis_t1_t12", "kyphosis_t4_t12", "lordosis", "axial_rotation_labels", "axial_rotation"):
            setattr(spine, key, fields[key])
        self._pubs["spine"].publish(spine)
        self._pubs["poses"].publish(rc.poses_to_pose_array({k: m.pose for k, m in models.items()}, header))
        faces = int(self._p("marker_faces"))
        if faces > 0:
            markers = []
            for k, m in models.items():
                small = self._marker_meshes.get(k, m.mesh, faces, self._shape_models.get(k), m.shape_coefficients)
                markers.append(rc.mesh_marker(k, level_index(k), m.pose, small.outer, small.faces,
                                              1 if k in corrected else 0, header, "spine"))
            self._pubs["markers"].publish(rc.markers_to_array(markers, header, "spine"))
        self.last_spine = spine


def main(args=None):
    """Console script ``spine_model_node``."""
    return run_node(SpineModelNode, args)


if __name__ == "__main__":
    sys.exit(main())
