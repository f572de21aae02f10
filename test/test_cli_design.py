"""`ptos design` through its command line (in process): JSON equal to the core's analysis, the map
figure, and a one-line error for a bad parameter file."""

import json

import cli_helpers
import pytest

from ptos_servo.core.design import analyse
from ptos_servo.core.params import PtosParams



def _ptos(*args):
    return cli_helpers.ptos(*args)


def test_design_json_and_plot(tmp_path):
    config = tmp_path / "c.yaml"
    config.write_text("controller:\n  ros__parameters:\n    zeta: 0.9\n    v_max: 100.0\n")
    out = tmp_path / "map.png"
    proc = _ptos("design", "--config", str(config), "--json", "--plot", str(out))
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    expected = analyse(PtosParams(zeta=0.9, v_max=100.0))
    assert report["gains"] == pytest.approx(expected["gains"])
    assert report["loop"]["b_ratio_high"] == pytest.approx(expected["loop"]["b_ratio_high"])
    assert report["loop"]["delay_margin"] == pytest.approx(expected["loop"]["delay_margin"])
    assert out.stat().st_size > 10_000 and out.read_bytes()[:4] == b"\x89PNG"


def test_design_text_and_error(tmp_path):
    proc = _ptos("design")
    assert proc.returncode == 0, proc.stderr
    assert "k1 = 1.52000" in proc.stdout and "delay margin" in proc.stdout
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller:\n  ros__parameters:\n    zeta: -1.0\n")
    proc = _ptos("design", "--config", str(bad))
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
