"""Every teaching script in examples/ runs, exits cleanly and writes a figure.

The scripts run as subprocesses, two at a time (they are independent), each with its own
temporary output folder; one of them gets the folder through ``LIFTEDILC_EXAMPLES_OUT``
instead of the command line.
"""

from __future__ import annotations

import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

# Examples run as subprocesses (examples/unbalance.py among them): the slow tier.
pytestmark = pytest.mark.slow

EXAMPLES = sorted((Path(__file__).resolve().parent.parent / "examples").glob("*.py"))
ENV_CASE = "lifting_and_toeplitz"  # also run with the output folder from the environment
TIMEOUT = 420  # a hang guard: the robust design example takes ~1 min on a quiet 2-core machine


def _run(script: Path, out: Path, via_env: bool) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("LIFTEDILC_EXAMPLES_OUT", None)
    args = [sys.executable, str(script)]
    if via_env:
        env["LIFTEDILC_EXAMPLES_OUT"] = str(out)
    else:
        args.append(str(out))
    cwd = out.parent
    cwd.mkdir(parents=True, exist_ok=True)
    return subprocess.run(args, capture_output=True, text=True, timeout=TIMEOUT, env=env,
                          cwd=cwd)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("examples")
    jobs = [(p, base / p.stem / "out", False) for p in EXAMPLES]
    jobs += [(p, base / (p.stem + "-env") / "out", True) for p in EXAMPLES if p.stem == ENV_CASE]
    with ThreadPoolExecutor(max_workers=2) as pool:
        procs = list(pool.map(lambda job: _run(*job), jobs))
    return {(job[0].stem, job[2]): (job[1], proc) for job, proc in zip(jobs, procs, strict=True)}


def test_examples_exist():
    assert EXAMPLES, "no example scripts found in examples/"
    assert any(p.stem == ENV_CASE for p in EXAMPLES)


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_and_writes_png(script: Path, runs):
    out, proc = runs[(script.stem, False)]
    assert proc.returncode == 0, f"{script.name} failed:\n{proc.stdout}\n{proc.stderr}"
    pngs = list(out.glob("*.png"))
    assert pngs, f"{script.name} wrote no PNG into {out}:\n{proc.stdout}"
    assert all(p.stat().st_size > 1000 for p in pngs)
    assert proc.stdout.strip(), f"{script.name} printed nothing for the student"


def test_example_output_from_environment(runs):
    """The output folder can also come from LIFTEDILC_EXAMPLES_OUT."""
    out, proc = runs[(ENV_CASE, True)]
    assert proc.returncode == 0, proc.stderr
    assert list(out.glob("*.png"))
