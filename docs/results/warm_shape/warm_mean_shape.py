# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr evaluate update --seed 1 --updates 2`` with each level's MEAN shape as the warm model, which is what
the registration node's warm starts fit (rigid, mean shape), instead of the last fitted shape, which is what
the core update fits (throw-away, 2026-12-22; the node's warm starts now fit the last shape too,
``spine.update.warm_search``; this script drops its coefficients).

usage: tools/venv_exec.sh python docs/results/warm_shape/warm_mean_shape.py translator|oracle OUT.json [--validation]
"""
import argparse
import sys

import xdrr_ros.evaluation.update as evaluation_update
import xdrr_ros.spine.update as spine_update


def mean_shape_search(shape_coefficients=()):
    """The warm start's search at the model's mean shape (the last fit's coefficients dropped)."""
    return dict(spine_update.UPDATE_SEARCH)


def main():
    spine_update.warm_search = mean_shape_search
    args = argparse.Namespace(seed=1, json=sys.argv[2], modes=10, workers=2, targets=sys.argv[1], weights_dir=None,
                              updates=2, validation="--validation" in sys.argv[3:])
    evaluation_update.run(args)


if __name__ == "__main__":
    main()
