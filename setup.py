# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""ament_python package xdrr_ros (colcon build in a ROS 2 workspace, or `pip install -e .` into the venv)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "xdrr_ros"

# One console script per ROS node: name -> module with main().
NODES = {
    "initial_models_node": "xdrr_ros.nodes.initial_models_node",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={"xdrr_ros.drr": ["raster.c"], "xdrr_ros.translation": ["weights/*.pt"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
    ],
    install_requires=["setuptools"],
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
