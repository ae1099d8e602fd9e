"""Re-run every example into docs/figures and record what it printed in docs/outputs.

Run from the repository's top level: ``python docs/_tools/regenerate_examples.py``.
The pages include the recorded outputs, so the numbers quoted next to the figures are the
ones the scripts printed when the figures were made.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def main() -> int:
    figures = ROOT / "docs" / "figures"
    outputs = ROOT / "docs" / "outputs"
    figures.mkdir(parents=True, exist_ok=True)
    outputs.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, MPLBACKEND="Agg")
    status = 0
    for script in sorted((ROOT / "examples").glob("*.py")):
        proc = subprocess.run([sys.executable, str(script.relative_to(ROOT)), "docs/figures"],
                              cwd=ROOT, env=env, capture_output=True, text=True)
        if proc.returncode:
            print(f"{script.name} failed:\n{proc.stderr}", file=sys.stderr)
            status = 1
            continue
        (outputs / f"{script.stem}.txt").write_text(proc.stdout, encoding="utf-8")
        print(f"{script.name}: ok")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
