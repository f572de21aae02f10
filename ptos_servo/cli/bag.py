"""``ptos bag info BAG`` and ``ptos bag reindex BAG``."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("bag", help="inspect or repair a bag")
    commands = parser.add_subparsers(title="bag commands", metavar="COMMAND", required=True)
    info = commands.add_parser("info", help="topics, counts, duration, files of a bag")
    info.add_argument("bag", type=Path)
    info.set_defaults(handler=run_info)
    reindex = commands.add_parser(
        "reindex", help="repair files of a killed recorder and rewrite metadata.yaml")
    reindex.add_argument("bag", type=Path)
    reindex.set_defaults(handler=run_reindex)


def run_info(args: argparse.Namespace) -> int:
    import warnings

    from ptos_servo.bag.reader import BagReader, BagWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagWarning)
        reader = BagReader(args.bag)
    meta = reader.metadata
    print(f"Bag:          {reader.path}")
    print(f"Version:      {meta.version} ({meta.storage_identifier}, {meta.ros_distro or '?'})")
    print(f"Files:        {', '.join(meta.relative_file_paths)}")
    print(f"Start:        {meta.starting_time * 1e-9:.9f} s")
    print(f"Duration:     {meta.duration * 1e-9:.9f} s")
    print(f"Messages:     {meta.message_count}")
    for topic in reader.topics.values():
        qos = topic.offered_qos_profiles[0] if topic.offered_qos_profiles else None
        qos_text = f"{qos.reliability}, {qos.durability}" if qos else "no QoS"
        print(f"  {topic.name} [{topic.type}] {topic.message_count} msgs ({qos_text})")
    for problem in reader.warnings:
        print(f"warning: {problem}")
    return 0


def run_reindex(args: argparse.Namespace) -> int:
    from ptos_servo.bag.reindex import reindex

    result = reindex(args.bag)
    for problem in result.problems:
        print(f"warning: {problem}")
    for path in result.rewritten:
        print(f"rewrote {path} (original kept as {path.name}.damaged)")
    print(f"indexed {result.metadata.message_count} messages in "
          f"{len(result.metadata.files)} file(s) of {args.bag}")
    return 0
