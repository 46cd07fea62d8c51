# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""xdrr_ros: 3D spine reconstruction from biplanar X-rays (X-ray -> DRR translation + mesh DRR registration).

The pure core (geometry, anatomy, drr, similarity, registration, phantom, evaluation) imports no ROS;
`xdrr_ros.nodes` holds the thin ROS 2 nodes.
"""

__version__ = "0.1.0"


def cache_dir():
    """Directory for caches (meshes, datasets, weights in training): $XDRR_CACHE or ~/.cache/xdrr_ros."""
    import os
    import pathlib

    path = pathlib.Path(os.environ.get("XDRR_CACHE", pathlib.Path.home() / ".cache" / "xdrr_ros"))
    path.mkdir(parents=True, exist_ok=True)
    return path
