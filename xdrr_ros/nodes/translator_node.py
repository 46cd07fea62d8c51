# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``translator_node`` (managed): biplanar X-rays + initial models -> per-vertebra DRR-like patches.

Subscribes (names remappable): ``xray/pa/image``, ``xray/pa/camera_info``, ``xray/lat/image``,
``xray/lat/camera_info`` (``sensor_msgs/Image`` + ``CameraInfo``; QoS :func:`~xdrr_ros.nodes.qos.xray_qos`:
RELIABLE by default, see there why; ``image_reliability: best_effort`` for sensor-data publishers) and
``xdrr/initial_models`` (``VertebraModelArray``, reliable + transient local). The four X-ray messages are
paired by stamp (:class:`~xdrr_ros.nodes.sync.StampSynchroniser`, ``sync_tolerance`` seconds, sets older than
``max_age`` seconds behind the newest stamp dropped as stale). Each pair is cropped and translated about the
latest initial models, or, for a pair at most ``spine_max_age`` s after the latest regularised spine
(``xdrr/spine``, ``follow_spine``), about that spine's vertebrae (:mod:`.spine_estimate`: the
intraoperative update crops about the last result) (core: ``translation.translator.Translator``) and
published on ``xdrr/drr_patches``
(``DrrPatchArray``, RELIABLE; header = the PA image's stamp, frame = ``frame_id``). Translation runs in a
background thread; while it is busy only the newest complete set waits
(:class:`~xdrr_ros.nodes.newest_only.NewestOnlyWorker`), so a pair rate above the translation rate is shed,
never queued.

Lifecycle: configure loads the weights (the heavy part) and creates the publisher and subscriptions;
activate starts processing; ``autostart`` (default true) does both at start-up. Bad input (wrong encoding,
NaN/Inf, image size not matching its CameraInfo, missing or degenerate P, a view missing or stale,
mismatched stamps, unknown labels, empty or duplicated model arrays) is logged and reported as ERROR on
``/diagnostics`` (stage ``input``) naming the topic; nothing is published for it and the next valid input is
processed. Stages on ``/diagnostics``: ``lifecycle``, ``input``, ``translation`` (with its timing), ``load``
(every pair accounted for, see :meth:`TranslatorNode.load_counts` and docs/reliability.md).
"""
from __future__ import annotations

import sys
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor

from rclpy.lifecycle import TransitionCallbackReturn
from sensor_msgs.msg import CameraInfo, Image
from xdrr_msgs.msg import DrrPatchArray, SpineReconstruction, VertebraModelArray

from . import diagnostics as diag
from .conversions import DEFAULT_FRAME_ID, drr_patch_to_msg, make_header, stamp_to_seconds
from .inputs import InputError, check_image_matches_view, xray_image, xray_view
from .model_library import SOURCES, MeshLibrary
from .newest_only import NewestOnlyWorker
from .node_base import ManagedNode, autostart, declare, declare_mesh_limit, run_node
from .qos import XRAY_DEPTH, latched_qos, result_qos, xray_qos
from .sequence_gaps import SequenceGaps
from .spine_estimate import SPINE_TOPIC, SpineEstimate, declare_follow_spine
from .sync import StampSynchroniser

VIEWS = ("pa", "lat")
INPUT_TOPICS = {(v, kind): f"xray/{v}/{kind}" for v in VIEWS for kind in ("image", "camera_info")}
MODELS_TOPIC = "xdrr/initial_models"
PATCHES_TOPIC = "xdrr/drr_patches"
CHOICES = {"mesh_source": SOURCES, "image_reliability": ("reliable", "best_effort")}
SYNC_QUEUE = 5  # messages held per X-ray input while its set is incomplete


class TranslatorNode(ManagedNode):
    """Pairs the X-rays, translates every vertebra's patch, publishes ``DrrPatchArray``."""

    choices = CHOICES

    def __init__(self, node_name: str = "translator_node", **kwargs):
        super().__init__(node_name, **kwargs)
        declare(self, "autostart", True, "configure and activate at start-up")
        declare(self, "frame_id", DEFAULT_FRAME_ID, "world frame of the calibrations and models")
        declare(self, "weights_dir", "", "directory of translator_<view>.pt ('' = the shipped weights)")
        declare(self, "patch_size", 0, "patch side in pixels the weights must have (0 = the weights' own)", 0, 1024)
        declare(self, "sync_tolerance", 0.05, "max stamp difference (s) within an X-ray set", 0.0, 10.0)
        declare(self, "max_age", 5.0, "drop X-ray messages this many seconds older than the newest (stale)",
                0.01, 3600.0)
        declare(self, "uncertainty_passes", 0, "stochastic dropout passes for the patch uncertainty (0 = none)",
                0, 64)
        declare(self, "bone_bright", True, "bone is bright in the X-ray images (attenuation display)")
        declare(self, "publish_xray_patch", True, "each DrrPatch also carries its X-ray patch (xray_patch: the "
                "registration's second target, its xray_weight; 64 KB per 128 px patch)")
        declare(self, "mesh_source", "auto", "where the vertebra meshes sizing the patches come from",
                choices=SOURCES)
        declare(self, "image_reliability", "reliable", "QoS reliability of the X-ray subscriptions",
                choices=CHOICES["image_reliability"])
        declare(self, "threads", 0, "torch threads (0 = torch's default)", 0, 64)
        declare(self, "max_image_pixels", 4096 * 4096, "most pixels (width x height) of an X-ray image or its "
                "CameraInfo; a larger one is rejected before it is converted", 1, 2 ** 31 - 1)
        declare_mesh_limit(self)
        declare_follow_spine(self)
        self.translator = None
        self.models, self.spine = None, SpineEstimate(self)
        self.last_patches = None
        self.processed = 0
        self._subs, self._pub, self._sync, self._library = [], None, None, None
        self._job, self._gaps, self._invalid, self._sets_rejected = None, {}, Counter(), 0
        autostart(self)

    # --- lifecycle ------------------------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        """Load the weights, create the publisher, the synchroniser and the subscriptions."""
        from ..translation.translator import Translator, TranslatorWeightsError

        t0 = time.perf_counter()
        try:
            self.translator = Translator(views=VIEWS, size=int(self._p("patch_size")) or None,
                                         weights_dir=self._p("weights_dir") or None,
                                         threads=int(self._p("threads")) or None)
        except TranslatorWeightsError as e:
            self.get_logger().error(str(e))
            self.diagnostics.set(diag.ERROR, f"configure failed: {e}", stage="lifecycle")
            return TransitionCallbackReturn.FAILURE
        self._library = MeshLibrary(self._p("mesh_source"))
        self._library.preload()  # the CT meshes: heavy start-up belongs to configure
        self._sync = StampSynchroniser(INPUT_TOPICS, float(self._p("sync_tolerance")), SYNC_QUEUE,
                                       float(self._p("max_age")))
        self._job = ThreadPoolExecutor(1, thread_name_prefix="xdrr_translate")
        self._worker = NewestOnlyWorker(self._translate_set, self._job.submit, self._translation_failed)
        self._gaps, self._invalid, self._sets_rejected = {k: SequenceGaps() for k in INPUT_TOPICS}, Counter(), 0
        self._pub = self.create_lifecycle_publisher(DrrPatchArray, PATCHES_TOPIC, result_qos())
        self._create_subscriptions()
        secs = time.perf_counter() - t0
        self.get_logger().info(f"configured: {self.translator.size} px patches, weights loaded in {secs:.2f} s")
        self.diagnostics.set(diag.OK, "configured", {"load_s": f"{secs:.3f}", "patch_size": self.translator.size},
                             stage="lifecycle")
        return TransitionCallbackReturn.SUCCESS

    def _create_subscriptions(self):
        qos = xray_qos(self._p("image_reliability") == "reliable")
        for key, topic in INPUT_TOPICS.items():
            kind = Image if key[1] == "image" else CameraInfo
            self._subs.append(self.create_subscription(kind, topic, lambda m, i, k=key: self._on_xray(k, m, i), qos))
        self._subs.append(self.create_subscription(VertebraModelArray, MODELS_TOPIC, self._on_models,
                                                   latched_qos()))
        self._subs.append(self.create_subscription(SpineReconstruction, SPINE_TOPIC,
                                                   self.spine.take, result_qos()))

    def close(self):
        """Wait for the set under way, drop the weights, subscriptions and publisher."""
        if self._job is not None:
            self._job.shutdown(wait=True, cancel_futures=True)
            self._job, self._worker = None, None
        for s in self._subs:
            self.destroy_subscription(s)
        self._subs = []
        if self._pub is not None:
            self.destroy_lifecycle_publisher(self._pub)
            self._pub = None
        self.translator, self._sync = None, None

    def _active(self):
        return self._state_machine.current_state[1] == "active"

    # --- inputs ---------------------------------------------------------------------------------------------
    def _models_changed(self, models, new_initialisation):
        if new_initialisation:   # crops about them from now on, not about the spine of the earlier ones
            self.spine.reset()

    def _on_xray(self, key, msg, info):
        topic = self.resolve_topic_name(INPUT_TOPICS[key])
        if self._sync is None:
            return None
        self._gaps[key].add(info.get("publication_sequence_number"))
        try:
            limit = int(self._p("max_image_pixels"))
            item = xray_image(msg, topic, limit) if key[1] == "image" else xray_view(msg, topic, limit)
        except InputError as e:
            self._invalid[key] += 1
            return self._reject(str(e), topic)
        matched = self._sync.add(key, stamp_to_seconds(msg.header.stamp), (msg.header, item))
        dropped = self._sync.drain_dropped()
        if dropped:
            names = ", ".join(f"{self.resolve_topic_name(INPUT_TOPICS[k])} @ {st:.3f} s ({why})"
                              for k, st, why in dropped)
            self._reject(f"X-ray messages dropped without a complete set within {self._sync.tolerance} s (a view "
                         f"missing, stale or with a mismatched stamp): {names}", INPUT_TOPICS[dropped[0][0]])
        if matched is not None:
            self._process(matched)
        return None

    # --- work -----------------------------------------------------------------------------------------------
    def _translate(self, images, views, models, header):
        out = []
        bright, with_xray = bool(self._p("bone_bright")), bool(self._p("publish_xray_patch"))
        for v in VIEWS:
            patches = self.translator.translate(images[v], v, views[v], models, bright,
                                                int(self._p("uncertainty_passes")))
            for label in models:
                p = patches[label]
                out.append(drr_patch_to_msg(label, v, p.image, p.a, views[v], make_header(
                    header.frame_id, header.stamp), p.uncertainty, p.xray if with_xray else None))
        return out

    def _checked_set(self, matched):
        """(images, views) of a complete set, or None when it cannot be translated (reported)."""
        if not self._active():
            return None
        if not self.models:
            return self._reject(f"X-ray set dropped: no initial models received on {MODELS_TOPIC}", MODELS_TOPIC)
        views, images = {}, {}
        for v in VIEWS:
            (_, (_, image)), (_, (_, view)) = matched[(v, "image")], matched[(v, "camera_info")]
            try:
                check_image_matches_view(image, view, self.resolve_topic_name(INPUT_TOPICS[(v, "image")]))
            except InputError as e:
                return self._reject(str(e), e.topic)
            views[v], images[v] = view, image
        return images, views

    def _process(self, matched):
        """A complete set (executor thread): checked, then handed to the translation thread."""
        checked = self._checked_set(matched)
        if checked is None:
            self._sets_rejected += 1
            return
        header = make_header(self._p("frame_id"), matched[("pa", "image")][1][0].stamp)
        spine = self.spine.for_pair(stamp_to_seconds(header.stamp))
        self._worker.offer((*checked, {k: spine.get(k, m) for k, m in self.models.items()}, header,
                            "spine" if spine else "initial models"))

    def _translate_set(self, item):
        """Translate and publish one set (translation thread)."""
        images, views, models, header, about = item
        t0 = time.perf_counter()
        out = DrrPatchArray(header=header)
        out.patches = self._translate(images, views, models, header)
        out.patches.sort(key=lambda m: (_order(m.label), VIEWS.index(m.view_name)))
        secs = time.perf_counter() - t0
        self._pub.publish(out)
        self.last_patches, self.processed = out, self.processed + 1
        self.diagnostics.set(diag.OK, f"{len(models)} vertebrae translated",
                             {"translation_s": f"{secs:.4f}", "stamp": f"{stamp_to_seconds(header.stamp):.3f}",
                              "sets_processed": self.processed, "cropped_about": about}, stage="translation")

    def _translation_failed(self, item, error):
        # a model that does not project, a network error: reported, no crash, the next set goes on
        stamp = stamp_to_seconds(item[3].stamp)
        self._reject(f"translation of the set stamped {stamp:.3f} s failed: {error!r}", INPUT_TOPICS[("pa", "image")])

    # --- load accounting ------------------------------------------------------------------------------------
    def load_counts(self):
        """Every X-ray pair, anchored on its PA image: ``pairs_seen`` (PA images the publisher sent since the
        first one received) = ``pairs_done`` (translated) + ``dropped_pairs`` + ``in_flight``; the drops by
        stage: lost below the application (DDS history overwritten, from sequence gaps), invalid, dropped by
        the synchroniser (incomplete set: queue full, stale, older than the set taken), set rejected, set
        superseded while translation was busy, translation failed. Per input: received, lost, invalid,
        synchroniser drops, queued and the most ever queued (bound ``sync_queue_bound``)."""
        if self._sync is None:
            return None
        sync = self._sync.counts()
        values = {}
        for key, c in sync.items():
            name, gaps = f"{key[0]}_{key[1]}", self._gaps[key]
            values.update({f"{name}_received": gaps.received,
                           f"{name}_dds_lost": gaps.lost if gaps.supported else "unknown",
                           f"{name}_invalid": self._invalid[key], f"{name}_sync_dropped": sum(c["dropped"].values()),
                           f"{name}_queued": c["queued"], f"{name}_max_queued": c["max_queued"]})
        pa = sync[("pa", "image")]
        dropped = {"lost_dds": self._gaps[("pa", "image")].lost, "invalid": self._invalid[("pa", "image")],
                   "sync": sum(pa["dropped"].values()), "rejected": self._sets_rejected}
        values.update(self._pair_counts(self._gaps[("pa", "image")].published, dropped, "sets", XRAY_DEPTH,
                                        queued=pa["queued"]))
        values.update({"sets_matched": self._sync.matched, "sync_queue_bound": self._sync.queue_size})
        return values


def _order(label):
    from ..anatomy.labels import level_index

    return level_index(label)


def main(args=None):
    """Console script ``translator_node``."""
    return run_node(TranslatorNode, args)


if __name__ == "__main__":
    sys.exit(main())
