"""Output targets (report -o, simulate --csv, sweep --csv): write what the user named, replace only files.

A regular file (or nothing yet) is replaced atomically; a symlink is followed;
a FIFO, a character device, '-' and /proc/self/fd/1 are written to directly
and stay what they were; bad paths fail before any computation; a full disk
is one line and exit 2 with nothing left behind.
"""
from __future__ import annotations

import contextlib
import os
import re
import select
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

from stabkit.cli.main import main as cli_main
from stabkit.spec import load_spec

T = load_spec(None).device.T
SIM = ["simulate", "--scenario", "virtual-wall", "--duration", "0.05"]
SIM_ROWS = 1 + round(0.05 / T) + 1  # header + samples 0..N
SWEEP = ["sweep", "--scenario", "virtual-wall", "--param", "K=1:30:2", "--duration", "0.05", "--workers", "1",
         "--no-progress"]
HTML = "<!doctype html><title>r</title>" + "<p>x</p>" * 30_000  # ~240 kB stand-in for a report


def cli(capsys, *argv):
    code = cli_main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code, out, err):
    return code == 2 and out == "" and err.startswith("error: ") and err.count("\n") == 1


@pytest.fixture
def fast_report(monkeypatch):
    """``stabkit report`` without its ~20 s of computation: a stand-in study and page."""
    import types

    import stabkit.report
    import stabkit.validation.study

    calls = []

    def fake_study(spec, progress=None):
        calls.append(spec.name)
        return types.SimpleNamespace(verdicts=[])

    monkeypatch.setattr(stabkit.validation.study, "run_study", fake_study)
    monkeypatch.setattr(stabkit.report, "make_report_html", lambda study, command="", date=None: HTML)
    return calls


@pytest.fixture
def no_computation(monkeypatch):
    """Fail the test if a simulation, sweep or report study starts."""
    import stabkit.sweep
    import stabkit.validation.run
    import stabkit.validation.study

    def must_not_run(*a, **k):
        raise AssertionError("the computation started before the output path was checked")

    monkeypatch.setattr(stabkit.validation.run, "run_scenario", must_not_run)
    monkeypatch.setattr(stabkit.sweep, "run_sweep", must_not_run)
    monkeypatch.setattr(stabkit.validation.study, "run_study", must_not_run)


def char_device(folder: Path, name: str, major: int, minor: int) -> Path:
    """A character device node in ``folder`` (root only; skipped where it cannot be made or opened)."""
    if os.geteuid() != 0:
        pytest.skip("creating a device node needs root")
    node = folder / name
    try:
        os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(major, minor))
        os.close(os.open(node, os.O_WRONLY))
    except PermissionError as exc:
        pytest.skip(f"device nodes cannot be made or opened here (no CAP_MKNOD or a nodev mount): {exc}")
    return node


def is_char(path: Path, major: int, minor: int) -> bool:
    st = os.lstat(path)
    return stat.S_ISCHR(st.st_mode) and (os.major(st.st_rdev), os.minor(st.st_rdev)) == (major, minor)


@contextlib.contextmanager
def small_tmpfs(size: str = "64k"):
    """A tiny tmpfs to fill up (root only; skipped where mount is not permitted)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    where = tempfile.mkdtemp(prefix="stabkit-full-")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", where], capture_output=True, text=True)
    if r.returncode != 0:
        os.rmdir(where)
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip() or r.returncode}")
    try:
        yield Path(where)
    finally:
        subprocess.run(["umount", where], check=False)
        os.rmdir(where)


class FifoReader(threading.Thread):
    """Reads a FIFO without blocking its own open (a writer that never comes does not hang the test)."""

    def __init__(self, path: Path):
        super().__init__(daemon=True)
        self.fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        self.data = bytearray()
        self.writer_done = threading.Event()

    def run(self):
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            # Look at the flag before the pipe: a select that timed out before the writer came says
            # nothing about data written since (this thread may run again only after finish()).
            done = self.writer_done.is_set()
            ready, _, _ = select.select([self.fd], [], [], 0.05)
            chunk = os.read(self.fd, 1 << 16) if ready else b""
            self.data += chunk
            if not chunk and done:
                break
        os.close(self.fd)

    def finish(self) -> bytes:
        self.writer_done.set()
        self.join(10)
        return bytes(self.data)


# ------------------------------------------------------------------ regular files and links
def test_regular_file_is_replaced_atomically_and_keeps_its_mode(capsys, tmp_path):
    f = tmp_path / "s.csv"
    f.write_text("old\n")
    os.chmod(f, 0o640)
    before = os.stat(f)
    code, out, err = cli(capsys, *SIM, "--csv", str(f))
    assert code == 0, err
    after = os.stat(f)
    assert after.st_ino != before.st_ino  # a new file renamed in, not the old one rewritten in place
    assert stat.S_IMODE(after.st_mode) == 0o640
    lines = f.read_text().splitlines()
    assert lines[0].startswith("t,theta,omega") and len(lines) == SIM_ROWS
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.csv"]


def test_a_new_file_gets_the_umask_mode_not_the_temporary_files_0600(capsys, tmp_path):
    old = os.umask(0o027)
    try:
        f = tmp_path / "new.csv"
        code, out, err = cli(capsys, *SIM, "--csv", str(f))
    finally:
        os.umask(old)
    assert code == 0, err
    assert stat.S_IMODE(os.stat(f).st_mode) == 0o640  # 0o666 & ~0o027, as open(..., "w") would make it


def test_symlink_to_a_regular_file_is_kept_and_its_target_updated(capsys, tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(real.name)
    code, out, err = cli(capsys, *SIM, "--csv", str(link))
    assert code == 0, err
    assert link.is_symlink() and os.readlink(link) == real.name
    assert real.read_text().startswith("t,theta,omega")


def test_symlink_to_proc_self_fd_1_writes_stdout_and_stays_a_link(capsys, tmp_path):
    link = tmp_path / "stdout"
    link.symlink_to("/proc/self/fd/1")
    code, out, err = cli(capsys, *SIM, "--csv", str(link))
    assert code == 0, err
    assert link.is_symlink() and os.readlink(link) == "/proc/self/fd/1"
    assert out.startswith("t,theta,omega") and len(out.splitlines()) == SIM_ROWS  # summary went to stderr
    assert "stable:" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["stdout"]


def test_dash_is_stdout(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = cli(capsys, *SIM, "--csv", "-")
    assert code == 0, err
    assert out.startswith("t,theta,omega") and len(out.splitlines()) == SIM_ROWS
    assert list(tmp_path.iterdir()) == []  # no file named '-'
    code, out, err = cli(capsys, *SIM, "--csv", "-", "--json")
    assert one_line_error(code, out, err) and "--csv" in err


# ------------------------------------------------------------------ FIFOs and devices
def through_fifo(capsys, folder: Path, *argv: str) -> str:
    """Run the CLI with a FIFO as the last argument and a reader on it; the text read."""
    fifo = folder / "pipe"
    os.mkfifo(fifo)
    reader = FifoReader(fifo)
    reader.start()
    code, out, err = cli(capsys, *argv, str(fifo))
    data = reader.finish().decode()
    assert code == 0, err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(p.name for p in folder.iterdir()) == ["pipe"]
    fifo.unlink()
    return data


def test_fifo_gets_the_data_streamed_and_stays_a_fifo(capsys, tmp_path):
    data = through_fifo(capsys, tmp_path, *SIM, "--csv")
    assert data.startswith("t,theta,omega") and len(data.splitlines()) == SIM_ROWS
    data = through_fifo(capsys, tmp_path, *SWEEP, "--csv")
    assert data.splitlines()[0].startswith("K,stable,passive") and len(data.splitlines()) == 3


def test_character_device_stays_a_device_for_every_writer(capsys, tmp_path, fast_report):
    null = char_device(tmp_path, "null", 1, 3)
    for argv in (SIM + ["--csv", str(null)], SWEEP + ["--csv", str(null)], ["report", "-o", str(null), "--quiet"]):
        code, out, err = cli(capsys, *argv)
        assert code == 0, (argv, err)
        assert is_char(null, 1, 3), argv
    assert sorted(p.name for p in tmp_path.iterdir()) == ["null"]
    # the real one too (only reached once the node above was left alone)
    code, out, err = cli(capsys, *SIM, "--csv", "/dev/null")
    assert code == 0, err
    assert is_char(Path("/dev/null"), 1, 3)


def test_report_to_a_fifo_and_to_stdout(capsys, tmp_path, fast_report):
    assert through_fifo(capsys, tmp_path, "report", "--quiet", "-o") == HTML
    code, out, err = cli(capsys, "report", "-o", "-", "--quiet")
    assert code == 0 and out == HTML


def test_dev_full_is_one_line_and_exit_2(capsys, tmp_path, fast_report):
    full = char_device(tmp_path, "full", 1, 7)  # what /dev/full is: every write fails with ENOSPC
    for argv in (SIM + ["--csv", str(full)], SWEEP + ["--csv", str(full)], ["report", "-o", str(full), "--quiet"]):
        code, out, err = cli(capsys, *argv)
        assert one_line_error(code, out, err), (argv, err)
        assert "No space left on device" in err
        assert is_char(full, 1, 7)


# ------------------------------------------------------------------ a full disk
def test_full_disk_leaves_the_old_file_and_nothing_else(capsys, fast_report):
    with small_tmpfs("64k") as disk:
        for name, argv in (("s.csv", ["simulate", "--scenario", "virtual-wall", "--duration", "0.3", "--csv"]),
                           ("r.html", ["report", "--quiet", "-o"])):
            f = disk / name
            f.write_text("previous\n")
            code, out, err = cli(capsys, *argv, str(f))
            assert one_line_error(code, out, err), (name, err)
            assert "No space left on device" in err
            assert f.read_text() == "previous\n"
            assert sorted(p.name for p in disk.iterdir()) == [name]
            f.unlink()


# ------------------------------------------------------------------ paths checked before the run
def test_missing_parent_folder_is_an_error_for_every_writer(capsys, tmp_path, no_computation):
    for flag, argv in (("--csv", SIM + ["--csv"]), ("--csv", SWEEP + ["--csv"]), ("-o", ["report", "--quiet", "-o"])):
        target = tmp_path / "nodir" / "out.txt"
        code, out, err = cli(capsys, *argv, str(target))
        assert one_line_error(code, out, err), (argv, err)
        assert flag in err and "does not exist" in err and str(tmp_path / "nodir") in err
        assert list(tmp_path.iterdir()) == []  # the folder is not created


def test_empty_path_is_an_error_naming_the_flag(capsys, tmp_path, monkeypatch, no_computation):
    monkeypatch.chdir(tmp_path)
    for flag, argv in (("--csv", SIM + ["--csv"]), ("--csv", SWEEP + ["--csv"]), ("-o", ["report", "--quiet", "-o"])):
        code, out, err = cli(capsys, *argv, "")
        assert one_line_error(code, out, err), (argv, err)
        assert err.startswith(f"error: {flag}: ") and "file name" in err
    assert list(tmp_path.iterdir()) == []


def test_unwritable_target_is_refused_before_the_run(capsys, tmp_path, no_computation):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    targets = ["/proc/x.html", str(blocker / "x.csv"), str(tmp_path)]  # /proc refuses new files even to root
    for flag, argv in (("--csv", SIM + ["--csv"]), ("--csv", SWEEP + ["--csv"]), ("-o", ["report", "--quiet", "-o"])):
        for target in targets:
            t0 = time.monotonic()
            code, out, err = cli(capsys, *argv, target)
            assert one_line_error(code, out, err), (argv, target, err)
            assert flag in err and repr(target) in err
            assert time.monotonic() - t0 < 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


# ------------------------------------------------------------------ temporary files after a kill
KILLED_WRITER = """
import sys, time
from stabkit.output import write_output

def chunks():
    yield "t,theta\\n" * 1000
    print("writing", flush=True)
    time.sleep(60)  # killed here, mid-write
    yield ""

write_output(sys.argv[1], chunks())
"""


def test_temp_file_of_a_killed_writer_is_cleaned_by_the_next_write(capsys, tmp_path):
    f = tmp_path / "s.csv"
    f.write_text("old\n")
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(f)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "writing"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    left = [p.name for p in tmp_path.iterdir() if p.name != "s.csv"]
    assert len(left) == 1 and re.fullmatch(rf"\.s\.csv\.stabkit-.+-{proc.pid}-[0-9a-f]{{8}}\.tmp", left[0]), left
    assert f.read_text() == "old\n"
    # a temp file of a process that is still running (pid 1) is someone's write in progress: kept
    alive = left[0].replace(f"-{proc.pid}-", "-1-")
    (tmp_path / alive).write_text("in progress")
    code, out, err = cli(capsys, *SIM, "--csv", str(f))
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([alive, "s.csv"])
    assert f.read_text().startswith("t,theta,omega")
