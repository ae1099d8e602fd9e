"""Start-up cost: ``import liftedilc`` and ``liftedilc --help`` load no heavy dependency.

Checked in fresh interpreters (subprocesses with this worktree on the path): which modules
an import pulls in is a fact, unlike a timing on a shared machine. python-control itself
imports matplotlib, so matplotlib is checked only for ``--help``.
"""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(code: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, cwd=ROOT, timeout=120, check=True)
    return out.stdout.strip()


def test_import_liftedilc_loads_neither_cvxpy_nor_numpy():
    loaded = _run("import sys, liftedilc; print(sorted(m for m in ('cvxpy', 'clarabel', "
                  "'numpy', 'scipy', 'control', 'liftedilc.synthesis', 'liftedilc.reporting')"
                  " if m in sys.modules))")
    assert loaded == "[]"


def test_first_use_of_a_core_name_still_does_not_load_cvxpy():
    loaded = _run("import sys, liftedilc; liftedilc.lift; liftedilc.certify; "
                  "liftedilc.QFilteredLaw; print('cvxpy' in sys.modules, "
                  "liftedilc.synthesize_learning_filter.__name__, 'cvxpy' in sys.modules)")
    assert loaded == "False synthesize_learning_filter True"


def test_help_loads_no_numerics():
    loaded = _run("import sys\nfrom liftedilc.cli import main\ntry:\n    main(['certify', "
                  "'--help'])\nexcept SystemExit:\n    pass\nprint(sorted(m for m in ('numpy', "
                  "'control', 'cvxpy', 'matplotlib') if m in sys.modules))")
    assert loaded.splitlines()[-1] == "[]"
