"""The documentation site builds cleanly, and its pages print what the code prints."""

from __future__ import annotations

import contextlib
import io
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"


def test_output_comparison_is_strict_on_text_and_tolerant_on_digits(compare_output):
    same = compare_output
    assert same("norm 1.113e-08, verdict monotonic", "norm 1.11e-08, verdict monotonic")
    assert not same("norm 1.5e-08, verdict monotonic", "norm 1.11e-08, verdict monotonic")
    assert not same("norm 1.11e-08, verdict inconclusive", "norm 1.11e-08, verdict monotonic")
    # Rounding residues agree to a factor, wall-clock times only when told to mask them.
    assert same("differ by 2.8e-12", "differ by 1.2e-12")
    assert not same("differ by 2.8e-11", "differ by 1.2e-12")
    assert not same("in 3.8 s", "in 0.7 s")
    assert same("in 3.8 s, 57 ms", "in 0.7 s, 15 ms", mask_times=True)
    assert not same("gain 3.8 samples", "gain 0.7 samples", mask_times=True)


def _blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


@pytest.mark.slow
def test_docs_build_strict(tmp_path: Path):
    pytest.importorskip("mkdocs")
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml"),
         "-d", str(tmp_path / "site")],
        capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{proc.stdout}\n{proc.stderr}"
    assert (tmp_path / "site" / "index.html").is_file()
    api = (tmp_path / "site" / "api" / "index.html").read_text(encoding="utf-8")
    assert "CausalToeplitz" in api, "the API page did not render the docstrings"
    package = ROOT / "liftedilc"
    public = [p.relative_to(package).with_suffix("").parts for p in package.rglob("*.py")
              if p.name != "__init__.py" and not any(
                  part.startswith("_") for part in p.relative_to(package).parts)]
    missing = [".".join(parts) for parts in public
               if f'id="liftedilc.{".".join(parts)}"' not in api]
    assert not missing, f"public modules missing from the API page: {missing}"
    tol = (tmp_path / "site" / "tolerances" / "index.html").read_text(encoding="utf-8")
    assert "<code>MARKOV_RTOL</code>" in tol, "the tolerance table was not generated"
    # Constants of subpackages too (the table once read only top-level modules).
    for name in ("DENSE_SVD_FACTOR", "INVERSE_GROWTH_THRESHOLD", "SOS_RTOL", "DEFAULT_GRID",
                 "ROBUST_GRID_RTOL"):
        assert f"<code>{name}</code>" in tol, f"{name} missing from the tolerance table"
    assert "tolerances-table" not in tol
    _assert_math_rendered(tmp_path / "site")


def _assert_math_rendered(site: Path) -> None:
    """Every formula is MathML in the built HTML: nothing waits for a script or a network."""
    pages = sorted(site.rglob("*.html"))
    theory = (site / "theory" / "convergence" / "index.html").read_text(encoding="utf-8")
    assert theory.count("<math") > 20, "the convergence page lost its rendered formulas"
    for page in pages:
        text = page.read_text(encoding="utf-8")
        assert 'class="arithmatex"' not in text, f"{page}: math left for a script to render"
        assert "cdn.jsdelivr" not in text and "mathjax" not in text.lower(), (
            f"{page}: the page loads MathJax from the network")
        for raw in ("\\[", "\\("):
            for m in re.finditer(re.escape(raw), text):
                # Raw TeX may appear only inside code (e.g. a docstring shown verbatim).
                before = text[:m.start()]
                assert before.count("<code") > before.count("</code>"), (
                    f"{page}: raw TeX {text[m.start():m.start() + 40]!r}")


def test_getting_started_has_the_readme_commands():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    page = (DOCS / "getting-started.md").read_text(encoding="utf-8")
    commands = _blocks(readme, "bash")
    assert len(commands) >= 2
    for cmd in commands:
        assert cmd in page, f"README command missing from docs/getting-started.md:\n{cmd}"


@pytest.mark.parametrize("page", ["getting-started.md", "tutorial.md"])
def test_page_outputs_are_what_the_code_prints(page: str, tmp_path: Path, monkeypatch,
                                               compare_output):
    """Run a page's python blocks in order; the printed text must equal its text blocks."""
    text = (DOCS / page).read_text(encoding="utf-8")
    code = "\n".join(_blocks(text, "python"))
    expected = "".join(_blocks(text, "text"))
    assert code and expected
    monkeypatch.chdir(tmp_path)  # the tutorial writes a certificate file
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, page, "exec"), {"__name__": "__docs__"})
    assert compare_output(out.getvalue(), expected), (
        f"{page} prints something else now:\n--- printed ---\n{out.getvalue()}"
        f"--- recorded ---\n{expected}")
