"""The pure core and the double integrator import without loading rclpy."""

import subprocess
import sys

MODULES = [
    "ptos_servo.core.params", "ptos_servo.core.observer", "ptos_servo.core.controller",
    "ptos_servo.core.simulate", "ptos_servo.core.metrics", "ptos_servo.core.limits",
    "ptos_sim.double_integrator", "ptos_servo.cli.offline",
]


def test_core_imports_without_rclpy():
    code = "import sys\n" + "".join(f"import {m}\n" for m in MODULES) + (
        "assert 'rclpy' not in sys.modules, 'rclpy loaded'\n"
        "import ptos_servo.core.params as p; assert p.PtosParams().k1 > 0\n"
        "print('ok')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().endswith("ok")
