"""Atomic writes, no silent overwrite, and the HTML report."""

import base64
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from liftedilc.errors import InvalidChoiceError, OutputExistsError  # noqa: E402
from liftedilc.outputs import OutputFolder, atomic_write  # noqa: E402
from liftedilc.reporting.html import Report  # noqa: E402


def test_atomic_write_refuses_overwrite(tmp_path):
    p = atomic_write(tmp_path / "a.json", "{}")
    with pytest.raises(OutputExistsError, match="a.json exists"):
        atomic_write(p, "new")
    assert p.read_text() == "{}"
    atomic_write(p, "new", force=True)
    assert p.read_text() == "new"
    assert [f.name for f in tmp_path.iterdir()] == ["a.json"]  # no temp files left


def test_output_folder_checks_every_name_before_writing(tmp_path):
    (tmp_path / "b.png").write_bytes(b"old")
    out = OutputFolder(tmp_path)
    out.add("a.html", "x")
    out.add("b.png", b"new")
    with pytest.raises(OutputExistsError, match="nothing was written"):
        out.write()
    assert not (tmp_path / "a.html").exists()
    assert (tmp_path / "b.png").read_bytes() == b"old"
    OutputFolder(tmp_path, force=True).write()  # empty: no-op
    out.force = True
    out.write()
    assert (tmp_path / "b.png").read_bytes() == b"new"


def test_failed_write_leaves_old_file(tmp_path, monkeypatch):
    p = atomic_write(tmp_path / "c.txt", "old")

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        atomic_write(p, "new", force=True)
    assert p.read_text() == "old"
    assert sorted(f.name for f in tmp_path.iterdir()) == ["c.txt"]


def test_bad_names(tmp_path):
    out = OutputFolder(tmp_path)
    with pytest.raises(InvalidChoiceError, match="plain file name"):
        out.add("../escape.txt", "x")
    with pytest.raises(InvalidChoiceError, match="plain file name"):
        out.add("", "x")
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputExistsError, match="not a folder"):
        OutputFolder(tmp_path / "file")


def test_report_embeds_figures_and_writes_pngs(tmp_path):
    r = Report("Test <report>")
    r.heading("Section")
    r.text("a < b")
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    r.figure("line", fig, "a line")
    written = r.write(tmp_path, extra_files={"certificate.json": "{}"})
    names = sorted(p.name for p in written)
    assert names == ["certificate.json", "line.png", "report.html"]
    page = (tmp_path / "report.html").read_text()
    assert "Test &lt;report&gt;" in page and "a &lt; b" in page
    b64 = page.split("data:image/png;base64,")[1].split('"')[0]
    assert base64.b64decode(b64) == (tmp_path / "line.png").read_bytes()
    assert "src=\"http" not in page  # self-contained
