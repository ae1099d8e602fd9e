"""Every teaching script in examples/ runs, exits cleanly and writes a figure."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parent.parent / "examples").glob("*.py"))


def test_examples_exist():
    assert EXAMPLES, "no example scripts found in examples/"


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_and_writes_png(script: Path, tmp_path: Path):
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("LIFTEDILC_EXAMPLES_OUT", None)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(script), str(out)], capture_output=True,
                          text=True, timeout=120, env=env, cwd=tmp_path)
    assert proc.returncode == 0, f"{script.name} failed:\n{proc.stdout}\n{proc.stderr}"
    pngs = list(out.glob("*.png"))
    assert pngs, f"{script.name} wrote no PNG into {out}:\n{proc.stdout}"
    assert all(p.stat().st_size > 1000 for p in pngs)
    assert proc.stdout.strip(), f"{script.name} printed nothing for the student"


def test_example_output_from_environment(tmp_path: Path):
    """The output folder can also come from LIFTEDILC_EXAMPLES_OUT."""
    script = next(p for p in EXAMPLES if p.stem == "lifting_and_toeplitz")
    out = tmp_path / "env-out"
    env = dict(os.environ, MPLBACKEND="Agg", LIFTEDILC_EXAMPLES_OUT=str(out))
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=120, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert list(out.glob("*.png"))
