# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Every xdrr_msgs message serialises to CDR and back unchanged; every field and constant is documented."""
from __future__ import annotations

import math
import pathlib
import re

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosidl_parser import definition as d

import xdrr_msgs.msg as xm

MSG_DIR = pathlib.Path(__file__).resolve().parents[1] / "msg_defs" / "msg"
MESSAGE_NAMES = sorted(p.stem for p in MSG_DIR.glob("*.msg"))


def _value(t, rng, depth):
    """A deterministic non-default value of rosidl type t."""
    if isinstance(t, d.Array):
        return [_value(t.value_type, rng, depth) for _ in range(t.size)]
    if isinstance(t, (d.UnboundedSequence, d.BoundedSequence)):
        n = 2 if depth < 3 else 1
        return [_value(t.value_type, rng, depth) for _ in range(n)]
    if isinstance(t, (d.UnboundedString, d.BoundedString)):
        return f"s{rng.integers(1000)}"
    if isinstance(t, d.NamespacedType):
        return _fill(getattr(__import__(".".join(t.namespaces), fromlist=[t.name]), t.name)(), rng, depth + 1)
    if isinstance(t, d.BasicType):
        name = t.typename
        if name in ("float", "double"):
            return float(rng.uniform(-10, 10))
        if name == "boolean":
            return True
        if name in ("octet", "char"):
            return bytes([int(rng.integers(1, 127))]) if name == "octet" else chr(int(rng.integers(65, 90)))
        if name.startswith("uint"):
            return int(rng.integers(1, 200))
        if name.startswith("int"):
            return int(rng.integers(-100, 100))
    raise TypeError(f"unhandled type {t!r}")


def _fill(msg, rng, depth=0):
    for slot, t in zip(msg.__slots__, msg.SLOT_TYPES):
        value = _value(t, rng, depth)
        field = slot.lstrip("_")
        if isinstance(t, (d.Array, d.UnboundedSequence)) and isinstance(t.value_type, d.BasicType):
            if t.value_type.typename in ("float", "double"):
                value = np.asarray(value, dtype=float).tolist()
        setattr(msg, field, value)
    return msg


def test_all_messages_are_generated():
    assert set(MESSAGE_NAMES) == {
        "VertebraModel", "VertebraModelArray", "DrrPatch", "DrrPatchArray", "VertebraRegistration",
        "VertebraRegistrationArray", "CobbAngle", "SpineReconstruction"}
    for name in MESSAGE_NAMES:
        assert hasattr(xm, name)


@pytest.mark.parametrize("name", MESSAGE_NAMES)
def test_round_trip(name):
    cls = getattr(xm, name)
    msg = _fill(cls(), np.random.default_rng(7))
    data = serialize_message(msg)
    back = deserialize_message(data, cls)
    assert back == msg
    assert back != cls() or msg == cls()
    # (bytes are not compared: CDR alignment padding is not guaranteed to be zeroed)
    assert deserialize_message(serialize_message(back), cls) == msg


def test_default_messages_round_trip():
    for name in MESSAGE_NAMES:
        cls = getattr(xm, name)
        assert deserialize_message(serialize_message(cls()), cls) == cls()


def test_nan_measures_survive():
    msg = xm.SpineReconstruction(kyphosis_t1_t12=math.nan, kyphosis_t4_t12=0.5, lordosis=math.nan)
    back = deserialize_message(serialize_message(msg), xm.SpineReconstruction)
    assert math.isnan(back.kyphosis_t1_t12) and math.isnan(back.lordosis) and back.kyphosis_t4_t12 == 0.5


def test_constants():
    assert (xm.VertebraRegistration.STATUS_OK, xm.VertebraRegistration.STATUS_LOW_CONFIDENCE,
            xm.VertebraRegistration.STATUS_FAILED, xm.VertebraRegistration.STATUS_SKIPPED) == (0, 1, 2, 3)
    assert (xm.VertebraModel.LANDMARK_LEFT_PEDICLE, xm.VertebraModel.LANDMARK_RIGHT_PEDICLE,
            xm.VertebraModel.LANDMARK_SUPERIOR_ENDPLATE, xm.VertebraModel.LANDMARK_INFERIOR_ENDPLATE) == (0, 1, 2, 3)
    assert (xm.CobbAngle.PLANE_CORONAL, xm.CobbAngle.PLANE_SAGITTAL) == ("coronal", "sagittal")


def test_fixed_sizes():
    m = xm.VertebraModel()
    assert len(m.landmarks) == 4
    assert m.scale == 0.0 and not m.has_mesh
    assert len(xm.DrrPatch().patch_transform) == 9
    back = deserialize_message(serialize_message(m), xm.VertebraModel)
    assert len(back.landmarks) == 4


@pytest.mark.parametrize("name", MESSAGE_NAMES)
def test_every_field_is_documented(name):
    """Each field or constant has a comment on its line or in the comment block right above it."""
    lines = (MSG_DIR / f"{name}.msg").read_text().splitlines()
    assert lines and lines[0].startswith("#"), "a message starts with a comment saying what it is"
    field = re.compile(r"^[A-Za-z][\w/]*(\[\d*\])?\s+[A-Za-z]\w*")
    for i, line in enumerate(lines):
        if not field.match(line):
            continue
        j = i - 1
        while j >= 0 and field.match(lines[j]) and "#" not in lines[j]:
            j -= 1  # a group of fields under one comment (e.g. view_names + similarity_per_view)
        assert "#" in line or (j >= 0 and lines[j].startswith("#")), f"{name}.msg:{i + 1} undocumented: {line}"
