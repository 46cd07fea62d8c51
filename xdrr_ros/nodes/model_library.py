# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Where the nodes get each vertebra's two-layer mesh (no ROS here): the translator needs it to size a
vertebra's patch, the registration to render it.

Sources (the nodes' ``mesh_source`` parameter):
- ``message``: the outer surface carried by the ``VertebraModel`` message (``has_mesh``); the message has one
  surface, so the inner layer equals the outer one (zero cortical thickness: the DRR is then 0.1 x the
  chord, a scaled copy that scale-invariant metrics such as NCC fit as well).
- ``phantom_ct``: the level's two-layer mesh of the bundled real CT (``phantom.models.ct_vertebra_model``,
  cached on disk), the stand-in for a mean shape of the statistical model.
- ``auto``: the message's mesh when present, else ``phantom_ct``.
"""
from __future__ import annotations

SOURCES = ("auto", "message", "phantom_ct")


class MeshUnavailableError(LookupError):
    """No mesh for a vertebra from the configured source."""


class MeshLibrary:
    """Caches one TwoLayerMesh per label from the configured source."""

    def __init__(self, source: str = "auto"):
        if source not in SOURCES:
            raise ValueError(f"mesh_source must be one of {SOURCES}, got {source!r}")
        self.source = source
        self._ct = {}

    def mesh(self, label: str, message_mesh=None):
        """The mesh of ``label``: ``message_mesh`` (a TwoLayerMesh decoded from the message, or None) or the
        CT's; raises MeshUnavailableError naming the label and the source."""
        if message_mesh is not None and self.source in ("auto", "message"):
            return message_mesh
        if self.source == "message":
            raise MeshUnavailableError(f"{label}: the model message carries no mesh (mesh_source 'message')")
        if label not in self._ct:
            from ..anatomy.labels import UnknownVertebraError, level_index
            from ..phantom.models import ct_vertebra_model

            try:
                level_index(label)
            except UnknownVertebraError as e:
                raise MeshUnavailableError(str(e)) from None
            try:
                self._ct[label] = ct_vertebra_model(label).mesh
            except (ValueError, KeyError) as e:
                raise MeshUnavailableError(f"{label}: no mesh in the bundled CT ({e})") from None
        return self._ct[label]

    def preload(self):
        """Load every complete level's CT mesh now (configure time) rather than at the first models; a no-op
        for ``mesh_source: message``. Returns the labels loaded."""
        if self.source == "message":
            return []
        from ..phantom.models import ct_vertebra_models

        for label, model in ct_vertebra_models().items():
            self._ct.setdefault(label, model.mesh)
        return list(self._ct)
