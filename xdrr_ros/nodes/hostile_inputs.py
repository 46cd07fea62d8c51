# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Hostile and oversized messages for the managed nodes' inputs, each with the text its rejection must
name (``test/test_hostile_input.py``, ``xdrr bench hostile``). Large payloads are built lazily and cheaply:
one ``MeshTriangle`` / ``Point`` / ``Pose`` object repeated, a zero-filled buffer."""
from __future__ import annotations

import array
import copy
from typing import Callable, NamedTuple

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseArray
from sensor_msgs.msg import Image
from shape_msgs.msg import MeshTriangle

LONG_TEXT = "X" * 10_000
CLIPPED = "(10000 characters)"  # how :func:`xdrr_ros.text.shown` ends a cut string of LONG_TEXT
HUGE_SIDE = 20_000


class Case(NamedTuple):
    """One hostile input: ``build(good)`` makes the message from a valid one of the same input (images need
    none); ``expect`` is in the rejection's reason; ``large``: a payload too big to send over DDS in a test
    (fed to the node's callback in-process)."""

    name: str
    topic: str
    build: Callable
    expect: str
    large: bool = False


def image_claiming(width: int, height: int, encoding: str = "32FC1", stamp=None) -> Image:
    """An Image whose header claims ``width`` x ``height`` but carries 16 bytes."""
    m = Image(width=width, height=height, encoding=encoding, step=width * 4)
    m.header.stamp.sec = 0 if stamp is None else stamp
    m.data = array.array("B", bytes(16))
    return m


def image_carrying(side: int) -> Image:
    """A consistent mono8 Image of ``side`` x ``side`` really carrying side^2 bytes (zeros)."""
    m = Image(width=side, height=side, encoding="mono8", step=side)
    m.data = array.array("B", bytes(side * side))
    return m


def _long_encoding(good=None):
    m = image_claiming(8, 8)
    m.encoding = LONG_TEXT
    return m


def _lying_step(good=None):
    m = image_claiming(64, 64)
    m.step = 2 ** 31
    return m


def image_cases(topic: str, gigabyte: bool = False) -> list[Case]:
    """X-ray image inputs; ``gigabyte`` adds a 32768^2 mono8 image (1 GiB of data)."""
    out = [Case(f"Image claiming {HUGE_SIDE}x{HUGE_SIDE} (16 B of data)", topic,
                lambda good=None: image_claiming(HUGE_SIDE, HUGE_SIDE), "max_image_pixels"),
           Case("Image claiming 4294967295x4294967295", topic,
                lambda good=None: image_claiming(2 ** 32 - 1, 2 ** 32 - 1), "max_image_pixels"),
           Case("Image claiming -20000x20000 (a uint32 field set negative)", topic,
                lambda good=None: image_claiming(-HUGE_SIDE, HUGE_SIDE), "negative size", large=True),
           Case("Image 64x64 with step 2^31 (data not step x height)", topic, _lying_step,
                "expected step x height"),
           Case("Image with a 10 kB encoding", topic, _long_encoding, CLIPPED),
           Case(f"Image {HUGE_SIDE}x{HUGE_SIDE} mono8 carrying 400 MB", topic,
                lambda good=None: image_carrying(HUGE_SIDE), "max_image_pixels", large=True)]
    if gigabyte:
        out.append(Case("Image 32768x32768 mono8 carrying 1 GiB", topic, lambda good=None: image_carrying(32768),
                        "max_image_pixels", large=True))
    return out


def _changed(good, change):
    """A deep copy of ``good`` after ``change(copy)``."""
    m = copy.deepcopy(good)
    change(m)
    return m


def _derived(name, topic, change, expect, large=False):
    """A Case whose message is a copy of the valid one after ``change(copy)``."""
    return Case(name, topic, lambda good: _changed(good, change), expect, large)


def _with_p(good, change):
    m = copy.deepcopy(good)
    p = np.array(good.p, dtype=float).reshape(3, 4)
    change(m, p)
    m.p = p.reshape(12)
    return m


def _zero_focal(m, p):
    p[0] = p[2] * (p[0, 3] / p[2, 3])  # row 0 proportional to row 2: fx = 0, P[:, :3] singular


def _detector(width, height):
    def change(m, p):
        m.width, m.height = width, height
    return change


def camera_info_cases(topic: str) -> list[Case]:
    """CameraInfo inputs, each derived from a valid one."""
    def case(name, change, expect):
        return Case(name, topic, lambda good: _with_p(good, change), expect)
    return [case("CameraInfo P x 1e300", lambda m, p: p.__imul__(1e300), "scale"),
            case("CameraInfo P x 1e-300", lambda m, p: p.__imul__(1e-300), "scale"),
            case("CameraInfo P[0, 0] = 1e300", lambda m, p: p.__setitem__((0, 0), 1e300), "singular"),
            case("CameraInfo P[1, 1] = 1.7e308", lambda m, p: p.__setitem__((1, 1), 1.7e308), "singular"),
            case("CameraInfo zero focal length", _zero_focal, "singular"),
            case("CameraInfo focal length 1e-6 x", lambda m, p: p.__setitem__(slice(0, 2), p[:2] * 1e-6),
                 "focal lengths"),
            case("CameraInfo source 1 km away", lambda m, p: p.__setitem__((slice(None), 3), p[:, 3] * 1e3),
                 "X-ray source"),
            case("CameraInfo P with NaN", lambda m, p: p.__setitem__((1, 2), np.nan), "non-finite"),
            case("CameraInfo P with -inf", lambda m, p: p.__setitem__((2, 3), -np.inf), "non-finite"),
            case("CameraInfo 0x0 detector", _detector(0, 0), "positive"),
            Case("CameraInfo -1x-1 detector (uint32 fields set negative)", topic,
                 lambda good: _with_p(good, _detector(-1, -1)), "negative size", large=True),
            case("CameraInfo 4294967295x4294967295 detector", _detector(2 ** 32 - 1, 2 ** 32 - 1),
                 "max_image_pixels")]


def _huge_mesh(faces):
    def change(m):
        v = m.vertebrae[0]
        tri = MeshTriangle()
        tri.vertex_indices = [0, 1, 2]
        v.has_mesh = True
        v.mesh.vertices = [Point(), Point(x=0.01), Point(y=0.01)]
        v.mesh.triangles = [tri] * faces
    return change


def _set_label(m):
    m.vertebrae[0].label = LONG_TEXT


def _set_frame(m):
    m.header.frame_id = LONG_TEXT


def _many_vertebrae(m):
    m.vertebrae = [m.vertebrae[0]] * 100_000


def _many_landmarks(m):
    m.vertebrae[0].landmarks = [Point()] * 10_000_000


def model_cases(topic: str, mesh_faces: int = 10_000_000) -> list[Case]:
    """VertebraModelArray inputs, each derived from a valid array (of at least two vertebrae, so a single
    bad vertebra leaves the others)."""
    def case(name, change, expect, large=False):
        return _derived(name, topic, change, expect, large)
    return [case(f"VertebraModel mesh of {mesh_faces} triangles", _huge_mesh(mesh_faces), "max_mesh_faces",
                 large=mesh_faces > 100_000),
            case("VertebraModel label of 10 kB", _set_label, CLIPPED),
            case("VertebraModelArray frame_id of 10 kB", _set_frame, CLIPPED),
            case("VertebraModelArray of 100000 vertebrae", _many_vertebrae, "more than the 25 possible", True),
            case("VertebraModel with 10 million landmarks", _many_landmarks, "landmarks must be 4", True)]


def _patch_claiming(m):
    m.patches[0].image = image_claiming(HUGE_SIDE, HUGE_SIDE, "32FC3")


def _uncertainty_claiming(m):
    m.patches[0].uncertainty = image_claiming(HUGE_SIDE, HUGE_SIDE)


def _patch_label(m):
    for p in m.patches:
        p.label = LONG_TEXT


def _patch_view(m):
    m.patches[0].view_name = LONG_TEXT


def _many_patches(m):
    m.patches = [m.patches[0]] * 10_000


def patch_cases(topic: str) -> list[Case]:
    """DrrPatchArray inputs, each derived from a valid array."""
    def case(name, change, expect, large=False):
        return _derived(name, topic, change, expect, large)
    return [case(f"DrrPatch image claiming {HUGE_SIDE}x{HUGE_SIDE}", _patch_claiming, "max_patch_pixels"),
            case(f"DrrPatch uncertainty claiming {HUGE_SIDE}x{HUGE_SIDE}", _uncertainty_claiming,
                 "max_patch_pixels"),
            case("DrrPatch labels of 10 kB", _patch_label, CLIPPED),
            case("DrrPatch view_name of 10 kB", _patch_view, CLIPPED),
            case("DrrPatchArray of 10000 patches", _many_patches, "more than the 50 possible", True)]


def _reg_label(m):
    m.registrations[0].label = LONG_TEXT


def _many_regs(m):
    m.registrations = [m.registrations[0]] * 10_000


def registration_cases(topic: str) -> list[Case]:
    """VertebraRegistrationArray inputs (spine_model_node), each derived from a valid array."""
    return [_derived("VertebraRegistration label of 10 kB", topic, _reg_label, CLIPPED),
            _derived("VertebraRegistrationArray of 10000 entries", topic, _many_regs, "more than the 25 possible",
                     True)]


def centre_cases(topic: str) -> list[Case]:
    """Body-centre inputs (spine_model_node)."""
    return [Case("PoseArray of 10 million body centres", topic,
                 lambda good=None: PoseArray(poses=[Pose()] * 10_000_000), "10000000 centres", True)]
