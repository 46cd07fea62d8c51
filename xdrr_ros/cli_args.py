# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Argument checking shared by every ``xdrr`` subcommand (no ROS, cheap to import).

Every bad argument ends the command before any heavy work with ONE line on stderr, ``xdrr <cmd>: argument
--x: why``, and exit status 2 (argparse's convention for usage errors):

- :class:`Parser` (the ``xdrr`` parser and its subparsers) prints that line instead of usage + error;
- the ``type=`` factories check a value as it is parsed: :func:`integer`, :func:`real` (finite, in a
  range), :func:`power_of_two`, :func:`int_list`, :func:`choice_list`, :func:`level`, :func:`level_list`,
  :func:`output_dir`, :func:`output_file`, :func:`input_path`; they never create or write anything;
- :class:`UsageError`, raised by a subcommand's ``run`` before its heavy work for what concerns several
  arguments together, is turned into the same line by :func:`run_command`.
"""
from __future__ import annotations

import argparse
import math
import os
import pathlib
import tempfile


class UsageError(ValueError):
    """Arguments that do not fit together; the message names them."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line, ``<prog>: <message>``, and exit status 2."""

    def error(self, message):
        """Print ``<prog>: <message>`` on stderr and exit with status 2."""
        self.exit(2, f"{self.prog}: {' '.join(str(message).split())}\n")


def run_command(module, parser, args) -> int:
    """``module.run(args)``; a :class:`UsageError` becomes ``parser.error`` (one line, status 2)."""
    try:
        return int(module.run(args) or 0)
    except UsageError as e:
        parser.error(str(e))
    return 2  # not reached: parser.error exits


def _range_text(lo, hi):
    if hi is None:
        return f">= {lo:g}"
    return f"in [{lo:g}, {hi:g}]"


def _number(kind, text, lo, hi):
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {'an integer' if kind is int else 'a number'}, "
                                         f"got {text!r}") from None
    if not math.isfinite(value) or value < lo or (hi is not None and value > hi):
        raise argparse.ArgumentTypeError(f"must be {_range_text(lo, hi)}, got {text}")
    return value


def integer(lo: int, hi: int | None = None):
    """``type=``: an integer in ``[lo, hi]`` (``hi`` None: no upper bound)."""
    def parse(text):
        return _number(int, text, lo, hi)
    parse.__name__ = "integer"
    return parse


def real(lo: float, hi: float | None = None):
    """``type=``: a finite number in ``[lo, hi]``."""
    def parse(text):
        return _number(float, text, lo, hi)
    parse.__name__ = "real"
    return parse


def power_of_two(lo: int, hi: int):
    """``type=``: a power of two in ``[lo, hi]``."""
    def parse(text):
        value = _number(int, text, lo, hi)
        if value & (value - 1):
            raise argparse.ArgumentTypeError(f"must be a power of 2 in [{lo}, {hi}], got {text}")
        return value
    parse.__name__ = "power_of_two"
    return parse


def _items(text):
    return [x.strip() for x in str(text).split(",") if x.strip()]


def int_list(lo: int, hi: int | None = None):
    """``type=``: comma-separated integers, each in ``[lo, hi]`` -> the text as given (empty allowed: the
    subcommand's default)."""
    def parse(text):
        for x in _items(text):
            _number(int, x, lo, hi)
        return text
    parse.__name__ = "int_list"
    return parse


def choice_list(choices, upper: bool = False):
    """``type=``: comma-separated values among ``choices`` (compared upper-cased with ``upper``) -> the
    text as given (the subcommand splits it)."""
    def parse(text):
        items = [x.upper() if upper else x for x in _items(text)]
        bad = [x for x in items if x not in choices]
        if bad:
            raise argparse.ArgumentTypeError(f"unknown {', '.join(bad)}; expected some of {', '.join(choices)}")
        return text
    parse.__name__ = "choice_list"
    return parse


def level(text):
    """``type=``: a vertebra label (C1..S1)."""
    from .anatomy.labels import UnknownVertebraError, level_index

    try:
        level_index(text)
    except UnknownVertebraError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return text


def level_list(text):
    """``type=``: comma-separated vertebra labels -> the text as given."""
    for label in _items(text):
        level(label)
    return text


def _writable_ancestor(path: pathlib.Path) -> str | None:
    """Why ``path`` (a folder or file to be created) cannot be created, or None: its nearest existing
    ancestor must be a folder we can create entries in (probed with an anonymous temporary file)."""
    parent = path.parent
    while not parent.exists():
        if parent == parent.parent:
            break
        parent = parent.parent
    if not parent.is_dir():
        return f"{parent} is not a folder"
    try:
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as e:
        return f"cannot write in {parent} ({e.strerror or e})"
    return None


def output_dir(text):
    """``type=``: a folder to write into: an existing writable folder, or one that can be created."""
    path = pathlib.Path(text).expanduser()
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} exists and is not a folder")
    why = _writable_ancestor(path / "x") if path.is_dir() else _writable_ancestor(path)
    if why:
        raise argparse.ArgumentTypeError(why)
    return text


def output_file(text):
    """``type=``: a file to write: not a folder, in a folder that exists or can be created, writable."""
    path = pathlib.Path(text).expanduser()
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder, expected a file path")
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text} is not writable")
    why = _writable_ancestor(path)
    if why:
        raise argparse.ArgumentTypeError(why)
    return text


def input_path(kind: str = "any"):
    """``type=``: an existing path: ``kind`` ``file``, ``dir`` or ``any``."""
    def parse(text):
        path = pathlib.Path(text).expanduser()
        if not path.exists():
            raise argparse.ArgumentTypeError(f"{text} does not exist")
        if (kind == "file" and not path.is_file()) or (kind == "dir" and not path.is_dir()):
            raise argparse.ArgumentTypeError(f"{text} is not a {'file' if kind == 'file' else 'folder'}")
        if not os.access(path, os.R_OK):
            raise argparse.ArgumentTypeError(f"{text} is not readable")
        return text
    parse.__name__ = "input_path"
    return parse


def add_validation_flag(parser):
    """``--validation``: run an experiment on the translator's validation variants (model selection)."""
    parser.add_argument("--validation", action="store_true",
                        help="the translator's validation variants (translation.dataset.VALIDATION_SEEDS: model "
                             "selection, never trained or evaluated on) instead of the evaluation variants of --seed; "
                             "--variants at most their number")


def check_validation_variants(args):
    """Refuse ``--validation`` with more ``--variants`` than there are validation variants."""
    from .translation.dataset import VALIDATION_SEEDS

    if args.validation and args.variants > len(VALIDATION_SEEDS):
        raise UsageError(f"--validation has {len(VALIDATION_SEEDS)} variants (seeds "
                         f"{', '.join(map(str, VALIDATION_SEEDS))}); --variants {args.variants} asks for more")
