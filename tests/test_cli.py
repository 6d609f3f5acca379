"""The command line: exit codes, messages on stderr, JSON on stdout."""

import json
import math
import subprocess
import sys

import pytest

from routeplan.cli import main

from .conftest import SCENARIOS
from .test_scenarios import BROKEN


def test_validate_bundled(capsys):
    assert main(["validate", *map(str, SCENARIOS)]) == 0
    out = capsys.readouterr().out
    assert out.count(": ok") == len(SCENARIOS)


def test_validate_broken_exit_2_with_every_error(tmp_path, capsys):
    bad = tmp_path / "broken.yaml"
    bad.write_text(BROKEN)
    assert main(["validate", str(bad), str(SCENARIOS[0])]) == 2
    captured = capsys.readouterr()
    lines = [ln for ln in captured.err.splitlines() if ln.startswith(str(bad))]
    assert len(lines) == 12
    assert all(ln.split(":")[1].isdigit() and ln.split(":")[2].isdigit() for ln in lines)
    assert "Traceback" not in captured.err
    assert ": ok" in captured.out


def test_analytic_commands(capsys):
    assert main(["analytic", "single-radar", "--r0", "1", "--rf", "1", "--theta-f", "45"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["cost"] == pytest.approx(0.615920, abs=5e-7)
    assert main(["analytic", "single-radar", "--r0", "1", "--rf", "1", "--theta-f", "70"]) == 3
    assert "no route" in capsys.readouterr().err
    assert main(["analytic", "single-radar", "--r0", "-1", "--rf", "1", "--theta-f", "30"]) == 2
    assert main(["analytic", "passive", "--r0", "1", "--rf", "1", "--theta-f", "60"]) == 0
    assert json.loads(capsys.readouterr().out)["cost"] == pytest.approx(2 * math.sin(math.radians(30)))


def test_console_script_and_version():
    out = subprocess.run([sys.executable, "-m", "routeplan.cli", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.startswith("routeplan ")
    out = subprocess.run([sys.executable, "-m", "routeplan.cli", "validate", "does-not-exist.yaml"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "no such file" in out.stderr and "Traceback" not in out.stderr
