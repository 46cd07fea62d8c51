# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""ament_python package xdrr_ros (colcon build in a ROS 2 workspace, or `pip install -e .` into the venv).

The C rasteriser ``xdrr_ros/drr/raster.c`` is built here as the extension ``xdrr_ros.drr._raster`` (plain C,
loaded with ctypes). It is optional: without a C compiler the install goes on and the renderer warns and
falls back to EGL on llvmpipe.
"""
from glob import glob

from setuptools import Extension, find_packages, setup

PACKAGE = "xdrr_ros"


def _cpu_has_avx2():
    """Whether this (the building) machine has AVX2 + FMA: the 4-wide pixel loop runs ~1.8x faster with them."""
    try:
        with open("/proc/cpuinfo") as fh:
            flags = next((line.split(":", 1)[1].split() for line in fh if line.startswith("flags")), [])
    except OSError:
        return False
    return {"avx2", "fma"} <= set(flags)


RASTER = Extension(
    f"{PACKAGE}.drr._raster", sources=[f"{PACKAGE}/drr/raster.c"], depends=[f"{PACKAGE}/drr/raster.h"],
    extra_compile_args=["-O3", "-fno-math-errno"] + (["-mavx2", "-mfma"] if _cpu_has_avx2() else []),
    libraries=["m"], optional=True)

# One console script per ROS node: name -> module with main().
NODES = {
    "initial_models_node": "xdrr_ros.nodes.initial_models_node",
    "translator_node": "xdrr_ros.nodes.translator_node",
    "registration_node": "xdrr_ros.nodes.registration_node",
    "spine_model_node": "xdrr_ros.nodes.spine_model_node",
    "mcap_recorder": "xdrr_ros.nodes.mcap_recorder",
    "mcap_replay": "xdrr_ros.nodes.mcap_replay",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={"xdrr_ros.translation": ["weights/*.pt"], "xdrr_ros.registration": ["calibration*.json"]},
    ext_modules=[RASTER],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml") + glob("config/*.xml"))),
    ],
    # the Python runtime dependencies (package.xml declares the same for rosdep; test_dependencies.py checks
    # both against the imports); versions are pinned in requirements.txt
    install_requires=["setuptools", "numpy", "scipy", "opencv-python-headless", "scikit-image", "matplotlib",
                      "trimesh", "fast-simplification", "PyYAML", "torch", "moderngl", "cma", "nibabel",
                      "tqdm", "mcap"],
    zip_safe=False,
    maintainer="xdrr_ros authors",
    maintainer_email="xdrr_ros@example.org",
    description="3D spine reconstruction from biplanar X-rays (X-ray -> DRR translation + mesh DRR registration)",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": ["xdrr = xdrr_ros.cli:main"]
        + [f"{name} = {module}:main" for name, module in NODES.items()],
    },
)
