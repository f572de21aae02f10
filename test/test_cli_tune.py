"""`ptos tune` and `ptos robustness` through the command line, in process (small budgets)."""

import cli_helpers

from ptos_servo.core.params import PtosParams


def _run(*args):
    return cli_helpers.ptos(*args)


def test_tune_writes_a_loadable_parameter_file_and_a_report(tmp_path):
    out = tmp_path / "tuned.yaml"
    proc = _run("tune", "--plant", "double-integrator", "--out", str(out), "--max-time", "20",
                "--max-evaluations", "4")
    assert proc.returncode == 0, proc.stderr
    assert "eval" in proc.stderr  # the progress line
    params = PtosParams.from_yaml(out)
    assert params.b == 1120.0 and params.u_max == 1.5
    report = (tmp_path / "tuned_report.md").read_text()
    assert "## Targets" in report and (tmp_path / "tuned_report.png").exists()
    assert "nominal ratio at 2π" in proc.stdout


def test_robustness_same_seed_same_output_and_bad_arguments_exit_2(tmp_path):
    a = _run("robustness", "--n", "12", "--plant", "double-integrator", "--seed", "3", "--out", str(tmp_path / "a"))
    b = _run("robustness", "--n", "12", "--plant", "double-integrator", "--seed", "3", "--out", str(tmp_path / "b"))
    assert a.returncode == 0, a.stderr
    assert a.stdout == b.stdout and "settling_ratio" in a.stdout
    bad = _run("robustness", "--n", "0")
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0
    missing = _run("tune", "--config", str(tmp_path / "nope.yaml"))
    assert missing.returncode == 2
