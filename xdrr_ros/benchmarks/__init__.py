# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Benchmarks behind `xdrr bench ...` (performance numbers come from here, never from tests)."""


def main_of(module, argv=None):
    """Run a benchmark module (``add_arguments`` + ``run``) as a script: what each ``bench/*.py`` does."""
    import argparse

    parser = argparse.ArgumentParser(prog=module.__name__.rsplit(".", 1)[-1],
                                     description=module.__doc__.strip().splitlines()[0])
    module.add_arguments(parser)
    return module.run(parser.parse_args(argv))
