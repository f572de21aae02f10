"""``ptos demo``: the paper's campaign over ROS, with figures, a report and a summary.

    ptos demo                          every campaign, lockstep (deterministic)
    ptos demo --only table2 fig9       a subset
    ptos demo --realtime               the nodes on the wall clock instead of lockstep
    ptos demo --out runs/mydemo        where to write (default: runs/demo-<date-time>)
    ptos demo --only faults            the fault-injection campaign (not in the default set)
    ptos demo --only tuned             the paper's gains beside ptos tune's (not in the default set)
    ptos demo --only canopen           the fault campaign over CANopen, emulated drive (not in the default set)

Each run starts simulator, controller, set-point driver and recorder as separate nodes
(``ptos run --record``). Per campaign it writes ``<out>/<campaign>/``: ``bags/`` (one MCAP
bag per run), the figures, ``report.md`` (paper beside this run, the physical limit and the
ratio; what was assumed) and ``summary.json``; ``<out>/report.md`` collects them. Prints the
main table at the end; exit status 1 if a reproduction check against the paper fails.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

CAMPAIGN_NAMES = ("table2", "fig9", "fig10", "fig11_12", "fig14", "tuned", "faults", "canopen")
#: Campaigns run only when named with --only (the fault-injection runs take minutes; tuned adds
#: 14 runs and a robustness study to the paper's reproduction).
ON_REQUEST = ("tuned", "faults", "canopen")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("demo", help="run the paper's campaign over ROS and report",
                                   description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", nargs="+", choices=CAMPAIGN_NAMES, metavar="CAMPAIGN",
                        help=f"campaigns to run (default: all but {', '.join(ON_REQUEST)})")
    parser.add_argument("--realtime", action="store_true", help="run the nodes in real time, not lockstep")
    parser.add_argument("--out", type=Path, help="output folder (default: runs/demo-<date-time>)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ptos_servo.demo.campaigns import all_campaigns
    from ptos_servo.demo.checks import check
    from ptos_servo.demo.document import write_campaign, write_index
    from ptos_servo.demo.report import scenario_result
    from ptos_servo.demo.runner import run_scenario

    campaigns = [c for name, c in all_campaigns().items()
                 if (name in args.only if args.only else name not in ON_REQUEST)]
    out = args.out or Path("runs") / time.strftime("demo-%Y%m%d-%H%M%S")
    if out.exists() and any(out.iterdir()):
        from ptos_servo.errors import UserError

        raise UserError(f"{out} exists and is not empty: choose another --out")
    faults = bool(args.only) and "faults" in args.only
    canopen = bool(args.only) and "canopen" in args.only
    mode = "realtime" if args.realtime else "lockstep"
    if (faults or canopen) and not campaigns:
        status = _run_faults(out / "faults") if faults else 0
        return max(status, _run_canopen(out / "canopen") if canopen else 0)
    total = sum(len(c.scenarios) for c in campaigns)
    print(f"ptos demo: {total} runs in {len(campaigns)} campaign(s), {mode}, into {out}", flush=True)
    started, done, all_checks, summaries = time.monotonic(), 0, [], {}
    for campaign in campaigns:
        results = []
        for scenario in campaign.scenarios:
            done += 1
            print(f"[{done:2d}/{total}] {campaign.name:<8} {scenario.label:<22} ", end="", flush=True)
            ran = run_scenario(scenario, out / campaign.name, mode=mode)
            result = scenario_result(scenario, ran.bag, ran.wall_time)
            first = result.first
            settled = "no move" if first is None else f"settled {first.settling_time:.4f} s"
            paper = "" if scenario.paper is None else f" (paper {scenario.paper:.3f})"
            print(f"{settled}{paper}  [{ran.wall_time:.1f} s]", flush=True)
            results.append(result)
        checks = check(campaign.name, results)
        all_checks += checks
        summaries[campaign.name] = write_campaign(campaign, results, checks, out / campaign.name, mode)
    write_index(out, summaries, all_checks, mode, time.monotonic() - started)
    print()
    print((out / "report.md").read_text(encoding="utf-8").split("\n## ", 2)[1].split("\n", 1)[1])
    for item in all_checks:
        print(item.line())
    print(f"\nreport: {out / 'report.md'}   summary: {out}/<campaign>/summary.json")
    faults_ok = _run_faults(out / "faults") == 0 if faults else True
    canopen_ok = _run_canopen(out / "canopen") == 0 if canopen else True
    return 0 if all(c.passed for c in all_checks) and faults_ok and canopen_ok else 1


def _run_canopen(out: Path) -> int:
    """The fault campaign over CANopen (in this process): table printed, 1 on a FAIL."""
    from ptos_servo.demo.canopen_faults import run_campaign

    print(f"ptos demo: faults over CANopen into {out}", flush=True)
    results = run_campaign(out, progress=lambda line: print(line, flush=True))
    print()
    print((out / "report.md").read_text(encoding="utf-8"))
    return 0 if all(r.passed for r in results) else 1


def _run_faults(out: Path) -> int:
    """The fault-injection campaign (each case in its own mode): table printed, 1 on a FAIL."""
    from ptos_servo.demo.fault_runner import run_campaign

    print(f"ptos demo: fault injection into {out}", flush=True)
    rows = run_campaign(out, progress=lambda line: print(line, flush=True))
    print()
    print((out / "report.md").read_text(encoding="utf-8"))
    return 0 if all(passed for _, _, passed, _ in rows) else 1
