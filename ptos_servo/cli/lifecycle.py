"""``ptos lifecycle``: a managed node's lifecycle, as ``ros2 lifecycle`` on a ROS install.

    ptos lifecycle get /controller                       its state (unconfigured, inactive, ...)
    ptos lifecycle list /controller                      the transitions possible now
    ptos lifecycle set /controller configure activate    transitions in order, each reported

The controller is a managed node (start it with ``autostart:=false`` to drive it by hand);
``set`` exits 1 when a transition fails (the node's log says why: e.g. an invalid parameter
at configure, a latched fault at activate). Waits are bounded by ``--timeout``.
"""

from __future__ import annotations

import argparse

from ptos_servo.nodes.lifecycle_client import TRANSITIONS


def register(subparsers) -> None:
    parser = subparsers.add_parser("lifecycle", help="get/set a managed node's lifecycle state",
                                   description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("action", choices=("get", "list", "set"))
    parser.add_argument("node", help="the node, e.g. /controller or /axis1/controller")
    parser.add_argument("transitions", nargs="*", metavar="TRANSITION",
                        help=f"set: {', '.join(TRANSITIONS)}")
    parser.add_argument("--timeout", type=float, default=30.0,
                        help="longest wait for the node's services and each response [s]")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ptos_servo.errors import UserError
    from ptos_servo.nodes.lifecycle_client import LifecycleClient, drive

    if args.action == "set":
        if not args.transitions:
            raise UserError("lifecycle set: name at least one transition")
        return 0 if drive(args.node, args.transitions, print, args.timeout) else 1
    if args.transitions:
        raise UserError(f"lifecycle {args.action}: takes no transitions")
    with LifecycleClient(args.node, args.timeout) as client:
        print(client.state() if args.action == "get" else "\n".join(client.available()))
    return 0
