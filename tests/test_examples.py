"""Every example runs as a newcomer would run it, with its output path as an argument."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run(name: str, *args: str) -> str:
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_pendulum_cart(tmp_path):
    out = tmp_path / "cart.json"
    stdout = run("pendulum_cart.py", str(out), "--M", "2.0", "--m", "0.3", "--l", "0.9")
    reports = json.loads(out.read_text())
    assert reports["interior: theta = 0.6"]["connection"] == "preserved"
    assert reports["exterior: wall x = 0.2"]["connection"] == "changed"
    assert reports["horizontal: f = 0.2"]["connection"] == "reversed"
    assert "paper: M + m = 2.300000000000" in stdout


def test_talos_symmetries(tmp_path):
    out = tmp_path / "talos.json"
    run("talos_symmetries.py", str(out), "--samples", "3")
    data = json.loads(out.read_text())
    assert data["gravity"]["algebra"] == ["x", "y", "yaw"]
    assert data["zero gravity"]["algebra"] == ["x", "y", "z", "roll", "pitch", "yaw"]
    assert data["gravity"]["foot"]["connection"] == "preserved"
    assert data["zero gravity"]["foot"]["connection"] == "changed"


def test_examples_are_short_scripts_with_a_main_guard():
    for path in EXAMPLES.glob("*.py"):
        text = path.read_text()
        assert text.startswith('"""'), path
        assert 'if __name__ == "__main__":' in text, path
        assert 30 <= len(text.splitlines()) <= 120, (path, len(text.splitlines()))
