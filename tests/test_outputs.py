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


# -- issue 12, item 4: outputs people can use ------------------------------------------

import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import textwrap  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from liftedilc.errors import LiftedILCError  # noqa: E402
from liftedilc.outputs import MANIFEST, OutputFolderError, check_output_folder  # noqa: E402

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "scenario.toml"


def _visible(folder):
    return sorted(p.name for p in Path(folder).iterdir() if not p.name.startswith("."))


def test_check_refuses_a_folder_under_a_regular_file(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputFolderError, match="file is a file, not a folder") as info:
        check_output_folder(tmp_path / "file" / "out" / "deeper")
    assert isinstance(info.value, LiftedILCError) and isinstance(info.value, OSError)
    assert "\n" not in str(info.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]   # nothing created
    with pytest.raises(OutputExistsError, match="not a folder"):
        check_output_folder(tmp_path / "file")


@pytest.mark.skipif(not Path("/sys/kernel").is_dir(), reason="needs Linux sysfs")
def test_check_refuses_a_read_only_place():
    # sysfs refuses mkdir even to root: a read-only place on any Linux test machine.
    with pytest.raises(OutputFolderError, match="not writable"):
        check_output_folder("/sys/kernel/liftedilc-out")


@pytest.mark.skipif(os.name == "nt" or os.geteuid() == 0,
                    reason="root (or Windows ACLs) ignore the permission bits")
def test_check_refuses_a_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(OutputFolderError, match="not writable"):
            check_output_folder(ro / "out")
        with pytest.raises(OutputFolderError, match="not writable"):
            check_output_folder(ro)
    finally:
        ro.chmod(0o700)


def test_cli_refuses_an_unwritable_folder_before_computing(tmp_path, monkeypatch, capsys):
    from liftedilc import cli
    from liftedilc.apps.amb import workflows

    def must_not_run(*args, **kwargs):
        raise AssertionError("computing started before the output folder was checked")

    monkeypatch.setattr(workflows, "analyze_scenario", must_not_run)
    monkeypatch.setattr(workflows, "reproduce_report_text", must_not_run)
    (tmp_path / "file").write_text("x")
    bad = str(tmp_path / "file" / "out")
    for argv in (["certify", str(EXAMPLE), "--out", bad, "--quiet"],
                 ["reproduce", "--out", bad, "--quiet"]):
        t0 = time.perf_counter()
        assert cli.main(argv) == 2
        assert time.perf_counter() - t0 < 5.0
        err = capsys.readouterr().err.strip()
        assert err.startswith("liftedilc: error: cannot create output folder") and "\n" not in err


@pytest.mark.skipif(os.name == "nt", reason="POSIX permission bits")
@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_files_and_folder_follow_the_umask(tmp_path, umask):
    old = os.umask(umask)
    try:
        # The reference: what plain open() and mkdir() create under the same umask.
        with open(tmp_path / "ref.txt", "w") as fh:
            fh.write("x")
        (tmp_path / "refdir").mkdir()
        out = OutputFolder(tmp_path / "out")
        out.add("report.html", "<html></html>")
        out.add("a.png", b"\x89PNG")
        out.write()
        single = atomic_write(tmp_path / "single.json", "{}")
    finally:
        os.umask(old)
    ref_file = (tmp_path / "ref.txt").stat().st_mode & 0o777
    ref_dir = (tmp_path / "refdir").stat().st_mode & 0o777
    assert ref_file == 0o666 & ~umask
    for p in (tmp_path / "out" / "report.html", tmp_path / "out" / "a.png", single):
        assert p.stat().st_mode & 0o777 == ref_file, p
    assert (tmp_path / "out").stat().st_mode & 0o777 == ref_dir


# The writer imports liftedilc.outputs alone (a bare package object instead of liftedilc's
# __init__, which takes seconds): the subprocess starts fast and is killed mid-write.
_WRITER = textwrap.dedent("""
    import os, sys, time, types
    pkg = types.ModuleType("liftedilc")
    pkg.__path__ = [sys.argv[4]]
    sys.modules["liftedilc"] = pkg
    import liftedilc.outputs as o
    target, force, pause = sys.argv[1], sys.argv[2] == "1", sys.argv[3] == "1"
    real = o._write_new
    count = [0]
    def slow(path, raw, mode):
        real(path, raw, mode)
        count[0] += 1
        if pause and count[0] == 3:
            print("mid", flush=True)
            time.sleep(60)
    o._write_new = slow
    out = o.OutputFolder(target, force=force)
    for i in range(6):
        out.add(f"f{i}.bin", bytes([i]) * 2_000_000)
    out.add("report.html", "new")
    print("start", flush=True)
    out.write()
    print("done", flush=True)
""")


def _writer(target, *, force=False, pause=True):
    import liftedilc

    return subprocess.Popen([sys.executable, "-c", _WRITER, str(target), str(int(force)),
                             str(int(pause)), str(Path(liftedilc.__file__).parent)],
                            stdout=subprocess.PIPE, text=True)


def _complete(folder, marker):
    names = _visible(folder)
    assert names == sorted([f"f{i}.bin" for i in range(6)] + ["report.html"]), names
    assert (Path(folder) / "report.html").read_text() == marker
    assert all((Path(folder) / f"f{i}.bin").stat().st_size == 2_000_000 for i in range(6))


def _kill(proc, wait_for="mid", delay=0.0):
    """kill -9 once the writer printed ``wait_for`` ("mid": three files into the folder)."""
    for line in proc.stdout:
        if line.strip() == wait_for:
            break
    else:
        raise AssertionError(f"the writer ended without printing {wait_for!r}")
    time.sleep(delay)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)


@pytest.mark.skipif(os.name == "nt", reason="kill -9")
def test_kill_9_mid_write_leaves_no_folder_and_the_next_run_succeeds(tmp_path):
    target = tmp_path / "run"
    proc = _writer(target)
    _kill(proc)
    assert not target.exists()                                  # not a partial folder
    assert any(p.name.startswith(".run.") for p in tmp_path.iterdir())  # its leftover
    out = OutputFolder(target)
    out.add("report.html", "next")
    out.write()                                                 # not refused
    assert _visible(target) == ["report.html"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # leftover cleaned
    assert sorted(p.name for p in target.iterdir()) == [MANIFEST, "report.html"]


@pytest.mark.skipif(os.name == "nt", reason="kill -9")
def test_kill_9_at_any_moment_gives_nothing_or_everything(tmp_path):
    for i, delay in enumerate((0.0, 0.01, 0.03, 0.1, 0.3)):
        target = tmp_path / f"run{i}"
        proc = _writer(target, pause=False)
        _kill(proc, "start", delay)
        if target.exists():
            _complete(target, "new")


@pytest.mark.skipif(os.name == "nt", reason="kill -9")
def test_force_replaces_the_folder_as_a_whole(tmp_path):
    target = tmp_path / "run"
    first = OutputFolder(target)
    first.add("report.html", "old")
    first.add("certificate-composite.json", "{}")      # the new run does not write this
    first.write()
    proc = _writer(target, force=True)                  # killed while writing the new one
    _kill(proc)
    assert _visible(target) == ["certificate-composite.json", "report.html"]
    assert (target / "report.html").read_text() == "old"
    proc = _writer(target, force=True, pause=False)     # runs to the end
    assert proc.communicate(timeout=60)[0].split() == ["start", "done"]
    _complete(target, "new")                            # no old file left over
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_force_in_a_shared_folder_keeps_foreign_files_and_drops_old_results(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    out = OutputFolder(tmp_path)
    out.add("report.html", "old")
    out.add("old-only.json", "{}")
    out.write()
    out = OutputFolder(tmp_path, force=True)
    out.add("report.html", "new")
    out.write()
    assert _visible(tmp_path) == ["notes.txt", "report.html"]
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert (tmp_path / "report.html").read_text() == "new"


def test_without_force_results_are_added_not_replaced(tmp_path):
    a = OutputFolder(tmp_path / "run")
    a.add("one.json", "1")
    a.write()
    b = OutputFolder(tmp_path / "run")
    b.add("two.json", "2")
    b.write()
    assert _visible(tmp_path / "run") == ["one.json", "two.json"]
