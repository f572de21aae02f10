"""Benchmark of the delay-aware observer: realtime 2 pi settling against lockstep.

Four recorded runs of the paper's square wave (2 pi, period 1 s) on the PMSM, each through
``ptos run`` with the paper's parameter files (the paper's controller):

1. lockstep (the reference: the plant waits for every command; no input delay),
2. realtime, ``input_delay`` 0 (the default: the observer assumes the command acts at
   the sample),
3. realtime, ``input_delay`` = the drive's measured delay from run 2 (or ``--tau``),
4. realtime, ``sample_timing: measured`` (each interval from the stamps, each command's delay
   = the controller's own latency + ``input_delay``, here the delivery beyond it: the
   median drive delay - the median command_latency of run 2).

``--drive-model``: the same with the drive model added (config/ptos_pmsm_drive.yaml, the
current-lag observer, tau_i > 0, which takes no input delay with the nominal timing: the
controller refuses the pair). Run 3 then models the delay in the lag instead, tau_i + tau: tau_i is the area of the
current step response's deficit (that file's note), and a pure delay tau adds exactly tau to
that area. Run 4 keeps tau_i (the measured timing models the delay).

The drive's delay: per command, the recorder's reception time (log_time, the same DDS
delivery the simulator gets) minus the command's header stamp (the encoder sample it
answers, stamped by the simulator at sampling; both on this machine's system clock); its
median over run 2. The controller's own share, ControllerState.command_latency, is printed
beside it. Prints per run the median settling time of the moves (p10-p90, n) and the ratio
of the realtime medians to lockstep's (the goal: within 1 % with the delay modelled).

    .venv/bin/python -m ptos_servo.workspace .venv/bin/python bench/bench_delay.py \
        [--cycles 20] [--tau S] [--out DIR] [--drive-model]

A script, not a test: on a loaded machine the realtime loop's stalls are extra delays.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ptos_servo.analysis.moves import analyze
from ptos_servo.analysis.run_data import RunData
from ptos_servo.bag.decode import read_topic_arrays
from ptos_servo.core.params import PtosParams
from ptos_servo.processes import isolated_ros_environment, ptos_argv

CONFIG = Path(__file__).resolve().parent.parent / "config"
PAPER = ("ptos_paper.yaml", "pmsm_60cb020c.yaml")
DRIVE = "ptos_pmsm_drive.yaml"


def record(out: Path, cycles: int, mode: str, files: tuple[str, ...], extra: Path | None = None) -> Path:
    """One ``ptos run`` of the square wave recorded to ``out`` with the parameter files
    ``files`` (in config/) and ``extra``; returns the bag."""
    configs = [arg for name in files for arg in ("--config", str(CONFIG / name))]
    if extra is not None:
        configs += ["--config", str(extra)]
    argv = ptos_argv("run", *configs, "--mode", mode, "--record", str(out),
                     "--setpoints", f"--square 6.283185307179586 --period 1 --cycles {cycles}")
    subprocess.run(argv, env=isolated_ros_environment(), check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60 + 10 * cycles)
    return out


def settling(bag: Path) -> np.ndarray:
    """Settling times [s] of the bag's moves (NaN: not settled)."""
    return np.array([m.settling_time for m in analyze(RunData.from_bag(bag))])


def drive_delay(bag: Path) -> tuple[float, float]:
    """(median command reception - its sample's stamp, median command_latency) [s]."""
    command = read_topic_arrays(bag, "/iq_command", ["header.stamp"])
    state = read_topic_arrays(bag, "/controller_state", ["command_latency"])
    latency = state["command_latency"]
    return (float(np.median(command["log_time"] - command["header.stamp"]) * 1e-9),
            float(np.median(latency[np.isfinite(latency)])))


def line(name: str, values: np.ndarray, reference: float) -> str:
    done = values[np.isfinite(values)]
    p10, p50, p90 = np.percentile(done, [10, 50, 90])
    return (f"{name:<34} settling median {p50 * 1e3:7.2f} ms (p10 {p10 * 1e3:.2f}, p90 "
            f"{p90 * 1e3:.2f}, n={done.size}, not settled {values.size - done.size})  "
            f"/ lockstep {p50 / reference:.4f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=20, help="square-wave cycles (2 moves each)")
    parser.add_argument("--tau", type=float, default=None, help="input_delay of run 3 [s] "
                        "(default: the drive's delay measured in run 2)")
    parser.add_argument("--out", type=Path, default=None, help="keep the bags here")
    parser.add_argument("--drive-model", action="store_true",
                        help="the controller with the drive model (run 3: tau_i + tau)")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench_delay_"))
    out.mkdir(parents=True, exist_ok=True)
    files = (*PAPER, DRIVE) if args.drive_model else PAPER
    lockstep = settling(record(out / "lockstep", args.cycles, "lockstep", files))
    bag0 = record(out / "realtime_tau0", args.cycles, "realtime", files)
    realtime0 = settling(bag0)
    delay, latency = drive_delay(bag0)
    tau = delay if args.tau is None else args.tau
    if args.drive_model:
        tau_i = PtosParams.from_files([CONFIG / name for name in files]).tau_i
        name, value = "tau_i", tau_i + tau
    else:
        name, value = "input_delay", tau
    delay_file = out / "delay.yaml"
    delay_file.write_text(f"/**/controller:\n  ros__parameters:\n    {name}: {value!r}\n")
    realtime_tau = settling(record(out / "realtime_tau", args.cycles, "realtime", files, delay_file))
    timing_file = out / "timing.yaml"
    timing = f"    input_delay: {max(delay - latency, 0.0)!r}\n"  # the delivery
    timing_file.write_text(f"/**/controller:\n  ros__parameters:\n    sample_timing: measured\n"
                           f"{timing}")
    realtime_timed = settling(record(out / "realtime_timed", args.cycles, "realtime", files,
                                     timing_file))
    reference = float(np.median(lockstep[np.isfinite(lockstep)]))
    print(f"drive delay (command reception - sample stamp), median {delay * 1e3:.3f} ms; "
          f"the controller's command_latency median {latency * 1e3:.3f} ms; bags in {out}")
    print(line("lockstep", lockstep, reference))
    print(line("realtime, input_delay 0", realtime0, reference))
    print(line(f"realtime, {name} {value * 1e3:.3f} ms", realtime_tau, reference))
    print(line("realtime, sample_timing measured", realtime_timed, reference))


if __name__ == "__main__":
    main()
