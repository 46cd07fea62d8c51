# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The latest regularised spine (``xdrr/spine``, published by ``spine_model_node``) as the best estimate of
the vertebrae for the next X-ray pair: ``translator_node`` crops about it and ``registration_node`` starts
from it, as ``xdrr evaluate update`` crops about and warm-starts from the last pipeline result (the
intraoperative update). It is used for a pair stamped at most ``spine_max_age`` s after it (``follow_spine``),
until initial models at other poses arrive (a new initialisation).
"""
from __future__ import annotations

from .conversions import stamp_to_seconds
from .inputs import InputError, model_array
from .model_library import MeshUnavailableError
from .node_base import declare

SPINE_TOPIC = "xdrr/spine"


def declare_follow_spine(node):
    """The two parameters of a node that follows the spine."""
    declare(node, "follow_spine", True, f"use the latest regularised spine ({SPINE_TOPIC}) for a pair stamped at "
            "most spine_max_age s after it (crops, warm starts); false: the initial models / own results only")
    declare(node, "spine_max_age", 30.0, "a spine older than this (s, by stamp) is not used", 0.0, 86400.0)


class _InitialModelMeshes:
    """The meshes of a node's initial models by label: a spine message carries none, and its vertebrae are
    the same models moved."""

    source = "phantom_ct"   # for inputs.model_array: never decode a message mesh

    def __init__(self, models):
        self.models = models or {}

    def mesh(self, label, message_mesh=None):
        if label not in self.models:
            raise MeshUnavailableError(f"{label}: not among the initial models")
        return self.models[label].mesh


class SpineEstimate:
    """The latest valid spine message of ``node`` (each vertebra with its initial model's mesh)."""

    def __init__(self, node):
        self.node = node
        self.reset()

    def reset(self):
        """Forget the spine (a new initialisation)."""
        self.stamp, self.models = None, {}

    def take(self, msg):
        """Validate ``msg`` (a ``SpineReconstruction``) as the node's model arrays are; a rejected one keeps
        the previous spine, each reject is an ERROR on the node's ``input`` stage."""
        node = self.node
        try:
            models, rejected = model_array(msg, SPINE_TOPIC, _InitialModelMeshes(node.models), node._p("frame_id"),
                                           int(node._p("max_mesh_faces")))
        except InputError as e:
            return node._reject(f"{e}; keeping the previous spine", e.topic)
        for reason in rejected:
            node._reject(reason, SPINE_TOPIC)
        self.stamp, self.models = stamp_to_seconds(msg.header.stamp), models
        return None

    def for_pair(self, stamp):
        """{label: VertebraModel} of the latest spine when the node follows it and the pair stamped ``stamp``
        comes at most ``spine_max_age`` s after it (not before it); else {}."""
        if (not self.models or not self.node._p("follow_spine")
                or not 0.0 <= stamp - self.stamp <= float(self.node._p("spine_max_age"))):
            return {}
        return self.models
