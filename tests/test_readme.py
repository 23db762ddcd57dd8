"""README's two set-up commands stay true, and CI runs the test one verbatim."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _bash_blocks() -> list[str]:
    return re.findall(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)


def test_readme_opens_with_launch_then_test_command():
    blocks = _bash_blocks()
    launch, test = blocks[0].strip(), blocks[1].strip()
    assert "pip install" in launch and launch.endswith(".venv/bin/robopaint-studio")
    assert "pip install" in test and "pytest" in test
    readme = (ROOT / "README.md").read_text()
    assert readme.index(launch) < readme.index(test) < readme.index("## What it does")


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text()
    assert "grep -m1 'pytest'" in ci and 'bash -c "$test_command"' in ci
    extracted = subprocess.run(
        ["bash", "-c", "awk '/^```bash$/{f=1;next} /^```$/{f=0} f' README.md | grep -m1 'pytest'"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout.strip()
    assert extracted == _bash_blocks()[1].strip()
