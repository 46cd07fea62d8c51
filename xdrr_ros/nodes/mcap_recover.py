# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr bag recover BAG [--output OUT]``: a finalised bag from an unfinalised or damaged one.

A recorder killed with SIGKILL, or stopped by a full disk, leaves ``BAG/<name>_0.mcap`` without its summary
and footer and no ``metadata.yaml``. This reads the file's intact records (:mod:`.mcap_intact`: every
complete chunk up to the first incomplete or damaged record, the recorded schemas and channel metadata,
QoS and type hashes included) and writes them as a new finalised bag folder ``OUT`` (default
``<BAG>_recovered`` beside it: the original is left untouched): ``<OUT name>_0.mcap`` with its summary and
Statistics, and ``metadata.yaml``. It prints how many messages it recovered per topic and where the source
stopped being readable.

    xdrr bag recover runs/20261214T071300Z/bag
"""
from __future__ import annotations

import pathlib
import sys

from .. import cli_args as check
from .mcap_bag import BagWriter, bag_file
from .mcap_intact import BagError, IntactReader


def default_output(bag) -> pathlib.Path:
    """``<bag folder>_recovered`` beside the bag folder (the folder of an .mcap file given directly)."""
    p = pathlib.Path(bag)
    folder = p if p.is_dir() else p.parent
    return folder.parent / f"{folder.name}_recovered"


def recover(bag, output=None, compression: str = "zstd") -> dict:
    """Copy the intact messages of ``bag`` into a new finalised bag folder; returns what was done:
    ``{"output", "messages", "topics" {topic: count}, "chunks", "stop" (a Stop or None), "orphans"}``.
    Raises BagError when the file is not a readable MCAP at all (nothing is written then)."""
    reader = IntactReader(bag_file(bag))
    out = pathlib.Path(output) if output else default_output(bag)
    writer = None
    try:
        for channel, message in reader.messages():
            if writer is None:
                writer = BagWriter(out, compression)
            if channel.topic not in writer.topics:
                schema = reader.schemas[channel.schema_id]
                writer.add_recorded_topic(channel.topic, schema.name, schema.data, channel.metadata)
            writer.write(channel.topic, message.data, message.log_time, message.publish_time)
        if writer is None:
            if reader.header is None:
                raise BagError(f"{reader.path} is not a readable MCAP file: {reader.stop}")
            writer = BagWriter(out, compression)  # a valid, empty bag
    finally:
        if writer is not None:
            writer.close()
    return {"output": out, "messages": writer.message_count, "chunks": reader.chunks, "stop": reader.stop,
            "topics": {k: t["count"] for k, t in writer.topics.items()}, "orphans": reader.orphans,
            "source": reader.path}


def add_arguments(parser):
    """``xdrr bag recover`` arguments."""
    parser.add_argument("bag", type=check.input_path(), help="bag folder (or .mcap file) left unfinalised or damaged")
    parser.add_argument("--output", type=check.output_dir, default="", help="new bag folder (default <bag>_recovered)")
    parser.add_argument("--compression", default="zstd", choices=("zstd", "lz4", "none"))


def run(args):
    """``xdrr bag recover``: 0 when a bag was written, 1 when the source is not a readable MCAP."""
    try:
        r = recover(args.bag, args.output or None, args.compression)
    except (BagError, OSError) as e:
        print(f"xdrr bag recover: error: {e}", file=sys.stderr)
        return 1
    counts = ", ".join(f"{k}: {n}" for k, n in r["topics"].items()) or "none"
    where = "the file is complete and finalised" if r["stop"] is None else str(r["stop"])
    orphans = f"; {r['orphans']} messages of unknown channels skipped" if r["orphans"] else ""
    print(f"xdrr bag recover: recovered {r['messages']} messages from {r['chunks']} complete chunks of "
          f"{r['source']} ({counts}); {where}{orphans}; wrote {r['output']}")
    return 0
