"""The README's Python example runs as printed (the README is what a new user copies first)."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def test_readme_python_example_runs() -> None:
    readme = (REPO_ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    assert len(blocks) == 1, "the README has one Python example"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    done = subprocess.run([sys.executable, "-c", blocks[0]], capture_output=True, text=True,
                          env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.strip().splitlines()
    # theta_t and the (m, 7) shape of q_t; then the plan's success and its stages, in order.
    assert re.fullmatch(r"-?\d+\.\d+(e-?\d+)? \(\d+, 7\)", lines[0]), lines
    assert lines[1].startswith(("True ['selection'", "False ['selection'")), lines
