"""``ptos analyze BAG [BAG ...]``: the moves of recorded runs, their metrics and figures.

Prints one table row a move (or, with ``--json``, ``{"moves": [...]}`` with a ``bag`` key
added to each move), and with ``--plots DIR`` writes ``DIR/moves.png`` (the four panels,
the bags overlaid) and ``DIR/moves_dq.png`` (when motor state is recorded).

A bag of a multi-axis run (``ptos run --axes N --record``) is analysed per axis
(:mod:`ptos_servo.analysis.axes`): every namespace holding the controller topic, or only
those of ``--axis``; the table gets an ``axis`` column, each JSON move an ``axis`` key, and
each axis is one run of the figures (labelled ``<bag> <axis>``). A single-axis bag reads as
before (no axis column or key).

Exit status: 0 when every bag was read (also when a bag holds no moves: a line on stderr
says so, e.g. a bag without a controller_state topic); 2 with a one-line error for a path
that is not a readable bag, a missing explicitly chosen topic or field, or bad parameters.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

#: Printed table: (header, Move attribute, format, scale).
COLUMNS: tuple[tuple[str, str, str, float], ...] = (
    ("start[s]", "start", "{:8.3f}", 1.0), ("y0[rad]", "y0", "{:8.3f}", 1.0),
    ("target[rad]", "target", "{:11.4f}", 1.0), ("settle[s]", "settling_time", "{:9.4f}", 1.0),
    ("overshoot[%]", "overshoot", "{:12.2f}", 1.0),
    ("sse[rad]", "steady_state_error", "{:9.2e}", 1.0),
    ("peak[rad/s]", "peak_speed", "{:11.1f}", 1.0), ("excess[%]", "speed_excess", "{:9.2f}", 1.0),
    ("sat[%]", "saturation", "{:6.1f}", 100.0), ("limit[s]", "limit", "{:8.4f}", 1.0),
    ("ratio", "ratio", "{:6.3f}", 1.0),
)


def register(subparsers: Any) -> None:
    from ptos_servo.analysis.moves import PAPER_B, PAPER_U_MAX

    parser = subparsers.add_parser(
        "analyze", help="metrics of the moves in recorded bags, and figures",
        description="Split each bag's run into moves at set-point changes; print per move the "
                    "2 % settling time, overshoot, steady-state error, peak speed, speed excess, "
                    "saturation share and the ratio to the physical limit. Exit status 0 also "
                    "when a bag holds no moves; 2 on an unreadable bag or bad option.")
    parser.add_argument("bags", nargs="+", metavar="BAG", help="bag directory or .mcap file")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument("--axis", action="append", metavar="NS",
                        help="analyse only this axis (namespace, e.g. /axis2) of a multi-axis "
                             "bag (repeatable; default: every axis found)")
    parser.add_argument("--plots", metavar="DIR", help="write PNG figures into DIR")
    parser.add_argument("--label", action="append", metavar="TEXT",
                        help="legend label of a bag (repeat in BAG order; default: bag name)")
    parser.add_argument("--topic-controller", default="controller_state", metavar="TOPIC",
                        help="ControllerState topic (default %(default)s; 'none' to ignore)")
    parser.add_argument("--topic-motor", default="motor_state", metavar="TOPIC",
                        help="MotorState topic, used if present (default %(default)s; 'none')")
    parser.add_argument("--topic-encoder", metavar="TOPIC",
                        help="position topic replacing the controller's, e.g. a JointState")
    parser.add_argument("--field-encoder", default="position[0]", metavar="FIELD",
                        help="position field of --topic-encoder (default %(default)s)")
    parser.add_argument("--topic-setpoint", metavar="TOPIC",
                        help="set-point topic replacing the controller's, e.g. a Float64")
    parser.add_argument("--field-setpoint", default="data", metavar="FIELD",
                        help="set-point field of --topic-setpoint (default %(default)s)")
    parser.add_argument("--u-max", type=float, default=PAPER_U_MAX,
                        help="actuator limit [A] (default %(default)s)")
    parser.add_argument("--b", type=float, default=PAPER_B,
                        help="plant gain b [rad/(s^2 A)] of the physical limit (default %(default)s)")
    parser.add_argument("--v-max", type=float, default=math.inf,
                        help="speed limit [rad/s] of the limit and the excess (default: none)")
    parser.set_defaults(handler=run)


def _topic(value: str | None) -> str | None:
    return None if value is None or value.lower() == "none" else value


def _table(rows: list[tuple[str, str, int, Any]]) -> str:
    with_axis = any(axis for _, axis, _, _ in rows)
    names = [f"{bag} {axis}" if with_axis else bag for bag, axis, _, _ in rows]
    headers = ["bag axis" if with_axis else "bag", "#"] + [c[0] for c in COLUMNS]
    width = max([len(headers[0])] + [len(name) for name in names])
    lines = [f"{headers[0]:<{width}} {headers[1]:>2} " + " ".join(
        f"{h:>{len(fmt.format(0.0))}}" for h, (_, _, fmt, _) in zip(headers[2:], COLUMNS))]
    for name, (_, _, index, move) in zip(names, rows):
        cells = []
        for _, attr, fmt, scale in COLUMNS:
            value = getattr(move, attr) * scale
            cell = fmt.format(value) if math.isfinite(value) else "-"
            cells.append(cell.rjust(len(fmt.format(0.0))))
        lines.append(f"{name:<{width}} {index:>2} " + " ".join(cells))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import json

    from ptos_servo.analysis import axes as bag_axes
    from ptos_servo.analysis.bag_fields import list_topics, open_bag
    from ptos_servo.analysis.moves import analyze
    from ptos_servo.analysis.run_data import BagTopics, RunData
    from ptos_servo.errors import UserError
    from ptos_servo.errors import TopicNotFoundError

    topics = BagTopics(controller=_topic(args.topic_controller), motor=_topic(args.topic_motor),
                       encoder=_topic(args.topic_encoder), encoder_field=args.field_encoder,
                       setpoint=_topic(args.topic_setpoint), setpoint_field=args.field_setpoint)
    labels = list(args.label or [])
    if len(labels) > len(args.bags):
        raise UserError(f"{len(labels)} --label options for {len(args.bags)} bags")
    runs, rows, records = [], [], []
    for i, bag in enumerate(args.bags):
        label = labels[i] if i < len(labels) else Path(bag).stem
        explicit = args.topic_encoder or args.topic_setpoint
        found = bag_axes.bag_axes(list_topics(open_bag(bag)), topics.controller)
        for axis in bag_axes.select_axes(found, args.axis, bag):
            where = f"{bag} {axis}" if axis else bag
            try:
                run_data = RunData.from_bag(bag, bag_axes.axis_topics(topics, axis),
                                            label=f"{label} {axis}" if axis else label)
            except TopicNotFoundError as exc:
                if explicit:
                    raise
                reason = str(exc).removeprefix(f"{Path(bag)}: ")
                print(f"ptos analyze: {where}: holds no moves: {reason}", file=sys.stderr)
                continue
            moves = analyze(run_data, u_max=args.u_max, b=args.b, v_max=args.v_max)
            if not moves:
                print(f"ptos analyze: {where}: holds no moves (the set-point never changes)",
                      file=sys.stderr)
                continue
            runs.append(run_data)
            for k, move in enumerate(moves, start=1):
                rows.append((bag, axis, k, move))
                records.append({"bag": bag} | ({"axis": axis} if axis else {}) | move.as_dict())
    if args.json:
        print(json.dumps({"moves": records}, indent=2))
    elif rows:
        print(_table(rows))
    if args.plots and runs:
        from ptos_servo.analysis.figures import write_figures

        for path in write_figures(runs, args.plots):
            print(f"ptos analyze: wrote {path}", file=sys.stderr)
    return 0
