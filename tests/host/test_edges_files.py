"""Dependable at the edges, round two: the file system and the file formats.

Every path the program opens is a regular file, inside the folder it
belongs to, read no further than its format's bound; special files are
refused by name and never waited on.  The CLI through a subprocess (with a
timeout: a hang fails the test), the shell's procedures on a live session.
"""

import json
import os
import time

import pytest

from nsklab.host.cli import main  # imported at collection: its ProgressBar binds sys.stderr once
from nsklab.host.lab import files as labfiles
from nsklab.host.lab.pc import LabPC, init_workdir
from nsklab.host.shell.commands import execute
from nsklab.traj import LabFileError, read_tra, safefile
from nsklab.traj.generators import FILE_ROWS
from tests.host.cli_helpers import copy_set, one_line, rpl

EXIT_REFUSED, EXIT_DIFFERS = 2, 1
SHORT = ["--cycles", "1", "--freq", "1", "--amp", "0.3"]
ROW = "0 0 1.00531 1.00531 -0 -0 \n"


def snapshot(folder) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file() and not p.is_symlink()}


# -- special files: refused by name, never waited on -----------------------------------------


def test_a_fifo_named_as_a_trajectory_is_refused_headless(tmp_path):
    init_workdir(tmp_path)
    os.mkfifo(tmp_path / "fifo.tra")
    before = snapshot(tmp_path)
    code, out, err = rpl("run", "--workdir", str(tmp_path), "--traj", "fifo.tra", "--cycles", "1", cwd=tmp_path,
                         timeout=60)  # fmt: skip
    assert code == EXIT_REFUSED, (out, err)
    assert "fifo.tra" in one_line(err) and "FIFO" in err
    assert snapshot(tmp_path) == before


def test_a_fifo_loaded_in_the_shell_is_refused_and_the_dsp_keeps_ticking(tmp_path):
    init_workdir(tmp_path)
    os.mkfifo(tmp_path / "fifo.tra")
    session = LabPC(tmp_path, speed=50.0)
    session.runner.start()
    try:
        execute(session, "load fifo.tra")
        deadline = time.time() + 10
        while session.runner.busy and time.time() < deadline:
            time.sleep(0.05)
        assert not session.runner.busy
        assert (
            session.runner.error is not None and "fifo.tra" in session.runner.error and "FIFO" in session.runner.error
        )
        t0 = session.ex.tick_count
        time.sleep(0.3)
        assert session.ex.tick_count > t0
    finally:
        session.runner.stop()


@pytest.mark.parametrize("flag", ["--plant-friction", "--friction-params"])
def test_a_device_as_the_friction_parameters_is_refused_at_once(tmp_path, flag):
    code, out, err = rpl("run", "--workdir", str(tmp_path), flag, "/dev/zero", *SHORT, cwd=tmp_path, timeout=60)
    assert code == EXIT_REFUSED, (out, err)
    assert "/dev/zero" in one_line(err) and "leads outside the working folder" in err  # not opened: outside
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "reader",
    [
        lambda p: read_tra(p),
        lambda p: labfiles.read_experiment(p),
        lambda p: labfiles.read_addresses(p),
        lambda p: labfiles.read_upload(p, 5),
        lambda p: labfiles.read_reference(p),
    ],
)
@pytest.mark.parametrize("special", ["fifo", "folder", "device"])
def test_every_lab_file_reader_refuses_special_files_by_name(tmp_path, reader, special):
    path = tmp_path / "x"
    if special == "fifo":
        os.mkfifo(path)
    elif special == "folder":
        path.mkdir()
    else:
        path = "/dev/zero"
    with pytest.raises(LabFileError, match={"fifo": "FIFO", "folder": "folder", "device": "device"}[special]):
        reader(path)


# -- bounds: reading stops past what the format holds ----------------------------------------


def test_a_traj_tra_past_the_bound_is_refused_at_its_row_without_reading_the_rest(tmp_path):
    path = tmp_path / "big.tra"
    rows = 4 * safefile.MIB // len(ROW)  # ~1.6e5 rows: well past TRA_BYTES
    path.write_text(ROW * rows)
    read = []
    real_read = safefile.read_bytes

    def spy(p, limit, folder=None, what="the file"):
        read.append(limit)
        return real_read(p, limit, folder, what)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(safefile, "read_bytes", spy)
        with pytest.raises(LabFileError, match=f"big.tra:{FILE_ROWS + 1}: more than {FILE_ROWS} rows"):
            read_tra(path)
    assert read and read[0] < path.stat().st_size


def test_a_traj_tra_of_one_endless_line_is_refused_by_its_size(tmp_path):
    path = tmp_path / "line.tra"
    path.write_text("0 " * safefile.MIB)
    with pytest.raises(LabFileError, match="larger than .* more than a traj.tra"):
        read_tra(path)


def test_an_aaaref_c_holds_at_most_the_firmwares_rows(tmp_path):
    from nsklab.firmware import PTS

    path = tmp_path / "aaaref.c"
    path.write_text("0 0 0 0 0 0 0\n" * (PTS + 1))
    with pytest.raises(LabFileError, match=f"aaaref.c:{PTS + 1}: more rows than the firmware's tables hold"):
        labfiles.read_reference(path)


def test_an_addresss_c_of_many_declarations_names_the_right_line(tmp_path):
    """The line numbers are counted on, not recounted from the start (10^5
    declarations took 118 s): the last of 10^4 is named by its own line."""
    lines = ["unsigned long addr_VF_kp1 = 0x0003002C; 2040\n"] * 10_000
    lines.append("unsigned long addr_VF_kp1 = 0x0003002C; 1,5\n")
    text = "".join(lines)
    with pytest.raises(LabFileError, match="addresss.c:10001: addr_VF_kp1 = '1,5'"):
        labfiles.parse_addresses(text, "addresss.c")
    entries = labfiles.parse_addresses(text.replace("1,5", "7"), "addresss.c")
    assert [e.line for e in entries] == list(range(1, 10_002))


def test_deeply_nested_friction_parameters_are_one_line(tmp_path):
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    code, out, err = rpl("run", "--workdir", str(tmp_path), "--plant-friction", "deep.json", *SHORT, cwd=tmp_path)
    assert code == EXIT_REFUSED and "deep.json" in one_line(err) and "nested" in err


def test_a_sweep_spec_that_is_a_fifo_or_too_large_is_refused(tmp_path):
    os.mkfifo(tmp_path / "fifo.toml")
    code, _, err = rpl("sweep", "fifo.toml", "--out", "out", cwd=tmp_path, timeout=60)
    assert code == EXIT_REFUSED and "FIFO" in one_line(err)
    (tmp_path / "big.toml").write_text("# x\n" * safefile.MIB)
    code, _, err = rpl("sweep", "big.toml", "--out", "out", cwd=tmp_path)
    assert code == EXIT_REFUSED and "big.toml" in one_line(err) and "larger than" in err
    (tmp_path / "deep.toml").write_text("x = " + "[" * 50_000 + "]" * 50_000 + "\n")
    code, _, err = rpl("sweep", "deep.toml", "--out", "out", cwd=tmp_path)
    assert code == EXIT_REFUSED and "deep.toml" in one_line(err)
    assert not (tmp_path / "out").exists()


# -- confinement: files named by other files stay beside them ---------------------------------


@pytest.fixture(scope="module")
def uploaded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("uploaded")
    code, out, err = rpl("run", "--workdir", str(folder), *SHORT, cwd=folder)
    assert code == 0, err
    return folder


@pytest.mark.parametrize("reference", ["../../etc/hostname", "/dev/zero", "..", ""])
def test_the_sidecar_cannot_name_a_reference_outside_the_logs_folder(uploaded, tmp_path, reference):
    folder = copy_set(uploaded, tmp_path / "set")
    sidecar = folder / "aaact.c.json"
    info = json.loads(sidecar.read_text())
    info["reference"] = reference
    sidecar.write_text(json.dumps(info))
    code, out, err = rpl("replay", "aaact.c", cwd=folder, timeout=60)
    assert code == EXIT_REFUSED, (out, err)
    assert "reference" in one_line(err) and "beside it" in err


def test_a_reference_table_that_is_a_symlink_to_a_device_is_refused(uploaded, tmp_path):
    folder = copy_set(uploaded, tmp_path / "set")
    (folder / "aaaref.c").unlink()
    (folder / "aaaref.c").symlink_to("/dev/zero")
    code, out, err = rpl("replay", "aaact.c", cwd=folder, timeout=60)
    assert code == EXIT_REFUSED, (out, err)
    assert "aaaref.c" in one_line(err)


def test_a_trajectory_named_relative_to_the_working_folder_stays_in_it(tmp_path):
    work = tmp_path / "work"
    init_workdir(work)
    (tmp_path / "outside.tra").write_text(ROW * 10)
    (work / "link.tra").symlink_to(tmp_path / "outside.tra")
    for name in ("../outside.tra", "link.tra"):
        code, out, err = rpl("run", "--workdir", str(work), "--traj", name, "--cycles", "1", cwd=work)
        assert code == EXIT_REFUSED, (out, err)
        assert "leads outside" in one_line(err)


def test_the_record_is_read_only_when_regular(uploaded, tmp_path):
    folder = copy_set(uploaded, tmp_path / "set")
    (folder / "aaact.c.rec.npz").unlink()
    os.mkfifo(folder / "aaact.c.rec.npz")
    code, out, err = rpl("replay", "aaact.c", cwd=folder, timeout=60)
    assert code == EXIT_REFUSED, (out, err)
    assert "FIFO" in one_line(err)


# -- an upload set is self-contained --------------------------------------------------------------


def test_a_later_upload_under_another_name_leaves_the_earlier_set_intact(tmp_path):
    init_workdir(tmp_path)
    code, _, err = rpl("run", "--workdir", str(tmp_path), *SHORT, "--out", "first.c", cwd=tmp_path)
    assert code == 0, err
    first = {n: (tmp_path / n).read_bytes() for n in ("first.c", "first.c.aaaref.c", "first.c.json", "first.c.rec.npz")}
    assert json.loads(first["first.c.json"])["reference"] == "first.c.aaaref.c"
    assert not (tmp_path / "aaaref.c").exists()  # the lab's aaact.c -> aaaref.c pairing is aaact.c's alone
    code, _, err = rpl("run", "--workdir", str(tmp_path), "--cycles", "1", "--traj", "circle", "--out", "second.c",
                       cwd=tmp_path)  # fmt: skip
    assert code == 0, err
    assert {n: (tmp_path / n).read_bytes() for n in first} == first
    for args in (["first.c"], ["--lab", "first.c"], ["second.c"]):
        code, out, err = rpl("replay", *args, cwd=tmp_path)
        assert code == 0, (args, out, err)
        assert "MIXED" not in out


def test_the_default_upload_keeps_the_labs_pairing(tmp_path):
    code, _, err = rpl("run", "--workdir", str(tmp_path), *SHORT, cwd=tmp_path)
    assert code == 0, err
    assert json.loads((tmp_path / "aaact.c.json").read_text())["reference"] == "aaaref.c"
    assert (tmp_path / "aaaref.c").exists() and not list(tmp_path.glob("*.aaaref.c"))
    assert labfiles.reference_of(tmp_path / "aaact.c") == os.path.join(tmp_path, "aaaref.c")


def test_replay_of_a_set_whose_reference_table_is_foreign_exits_1(uploaded, tmp_path):
    folder = copy_set(uploaded, tmp_path / "set")
    other = tmp_path / "other"
    code, _, err = rpl("run", "--workdir", str(other), "--cycles", "1", "--traj", "circle", cwd=tmp_path)
    assert code == 0, err
    (folder / "aaaref.c").write_bytes((other / "aaaref.c").read_bytes())
    code, out, err = rpl("replay", "aaact.c", cwd=folder)
    assert code == EXIT_DIFFERS, (out, err)
    assert "MIXED SET" in out and "aaaref.c is not the reference table of this upload" in out


# -- rescue never loses a run silently --------------------------------------------------------------


@pytest.fixture(scope="module")
def pending_upload():
    from nsklab.host.core.experiment import run
    from nsklab.host.core.spec import ExperimentSpec
    from nsklab.host.lab.pc import capture_upload

    result = run(ExperimentSpec(controller="PD", amp=0.3, freq=1.0, cycles=1))
    return capture_upload(result.session, "aaact.c", "aaaref.c")


def full_disk_in(*folders):
    """os.fsync failing with ENOSPC for files in `folders` (a disk full there)."""
    real = os.fsync

    def fsync(fd):
        where = os.readlink(f"/proc/self/fd/{fd}")
        if any(where.startswith(os.fspath(f)) for f in folders):
            raise OSError(28, "No space left on device")
        return real(fd)

    return fsync


def test_a_rescue_on_a_full_disk_leaves_no_partial_file_and_goes_to_the_temporary_folder(
    tmp_path, monkeypatch, pending_upload
):
    import tempfile

    import numpy as np

    from nsklab.host.lab import pc

    work, temp = tmp_path / "work", tmp_path / "temp"
    work.mkdir()
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", os.fspath(temp))
    monkeypatch.setattr(os, "fsync", full_disk_in(work))
    with pytest.raises(pc.UploadFailed, match="No space left on device") as failed:
        pc.write_or_rescue(pending_upload, work / "aaact.c", work / "aaaref.c")
    assert os.listdir(work) == []  # not the upload's files, not a truncated rescue, no temporary file
    assert os.path.dirname(failed.value.rescue) == os.fspath(temp) and os.listdir(temp) == [
        os.path.basename(failed.value.rescue)
    ]
    with np.load(failed.value.rescue) as z:
        assert z["saved"].shape == (500, 2) and int(z["mode"]) == 5


def test_when_nothing_can_be_written_the_loss_is_its_own_error_saying_what_was_lost(
    tmp_path, monkeypatch, pending_upload
):
    import tempfile

    from nsklab.host.lab import pc

    work, temp = tmp_path / "work", tmp_path / "temp"
    work.mkdir()
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", os.fspath(temp))
    monkeypatch.setattr(os, "fsync", full_disk_in(work, temp))
    with pytest.raises(pc.RescueFailed) as lost:
        pc.write_or_rescue(pending_upload, work / "aaact.c", work / "aaaref.c")
    message = str(lost.value)
    assert "\n" not in message and not isinstance(lost.value, pc.UploadFailed)
    assert "upload to" in message and "lost" in message and "500 records of save mode 5" in message
    assert os.fspath(work) in message and os.fspath(temp) in message
    assert os.listdir(work) == [] and os.listdir(temp) == []


def test_two_rescues_in_the_same_second_are_two_files(tmp_path, monkeypatch, pending_upload):
    from nsklab.host.lab import pc

    monkeypatch.setattr(pc.time, "strftime", lambda fmt: "20261216-000000")
    first, second = pc.rescue_upload(pending_upload, tmp_path), pc.rescue_upload(pending_upload, tmp_path)
    assert first != second and sorted(os.listdir(tmp_path)) == sorted(os.path.basename(p) for p in (first, second))


# -- output paths: a folder is never renamed; a read-only folder is one line -------------------------


@pytest.mark.parametrize("kind", [["sin", "0.8", "0.2", "0.8", "0.2"], ["circle"]])
def test_rpl_traj_onto_an_existing_folder_is_refused_and_the_folder_kept(tmp_path, kind):
    (tmp_path / "DIR").mkdir()
    (tmp_path / "DIR" / "keep.txt").write_text("mine")
    code, out, err = rpl("traj", *kind, "-o", "DIR", cwd=tmp_path)
    assert code == EXIT_REFUSED, (out, err)
    assert "DIR: is a folder" in one_line(err)
    assert sorted(os.listdir(tmp_path)) == ["DIR"] and (tmp_path / "DIR" / "keep.txt").read_text() == "mine"


def read_only(monkeypatch, folder):
    """A read-only file system at `folder`: creating a file or folder there fails with EROFS
    (root ignores chmod, so the test makes the system calls fail as a read-only mount does)."""
    import errno
    import tempfile

    real_mkstemp, real_mkdir = tempfile.mkstemp, os.mkdir

    def under(path):
        return os.path.abspath(os.fspath(path)).startswith(os.fspath(folder))

    def mkstemp(*args, dir=None, **kwargs):
        if dir is not None and under(dir):
            raise OSError(errno.EROFS, "Read-only file system", os.fspath(dir))
        return real_mkstemp(*args, dir=dir, **kwargs)

    def mkdir(path, *args, **kwargs):
        if under(path):
            raise OSError(errno.EROFS, "Read-only file system", os.fspath(path))
        return real_mkdir(path, *args, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    monkeypatch.setattr(os, "mkdir", mkdir)


@pytest.mark.parametrize(
    "command",
    [
        ["run", "--workdir", "{ro}", *SHORT],
        ["init", "{ro}"],
        ["traj", "sin", "0.8", "0.2", "0.8", "0.2", "-o", "{ro}/traj.tra"],
        ["sweep", "{spec}", "--out", "{ro}/out"],
    ],
)
def test_a_read_only_working_folder_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, command):
    ro = tmp_path / "ro"
    ro.mkdir()
    spec = tmp_path / "s.toml"
    spec.write_text("[base]\ncycles = 1\n")
    read_only(monkeypatch, ro)
    args = [a.format(ro=ro, spec=spec) for a in command]
    assert main(args) == EXIT_REFUSED
    line = one_line(capsys.readouterr().err)
    assert os.fspath(ro) in line and "read-only" in line and "Errno" not in line
    assert os.listdir(ro) == []


def test_the_shell_reads_no_note_through_a_symlink_out_of_the_working_folder(tmp_path):
    work = tmp_path / "work"
    init_workdir(work)
    (tmp_path / "elsewhere.json").write_text('{"points": 100}')
    (work / "traj.tra.json").unlink()
    (work / "traj.tra.json").symlink_to(tmp_path / "elsewhere.json")
    session = LabPC(work, speed=None)
    from nsklab.host.core.runner import RPLError

    with pytest.raises(RPLError, match="traj.tra.json: leads outside"):
        session.runner.run(session.read_traj_from_file("traj.tra"), "load")


def test_in_the_shell_upload_first_another_trajectory_upload_second_keeps_first_whole(tmp_path):
    """The shell's way: upload first.c, load another trajectory, upload
    second.c (and one into a subfolder): each set keeps its own table."""
    from nsklab import traj
    from nsklab.host.analysis import replay
    from tests.host.test_session import scripted_session

    session, _ = scripted_session(tmp_path, None)
    session.upload("first.c")
    first = {n: (tmp_path / n).read_bytes() for n in ("first.c", "first.c.aaaref.c", "first.c.json", "first.c.rec.npz")}
    traj.write_tra(tmp_path / "other.tra", traj.sine(0.2, 0.5, 0.2, 0.5))
    session.runner.run(session.read_traj_from_file("other.tra"), "load")
    (tmp_path / "sub").mkdir()
    session.upload("second.c")
    session.upload("sub/third.c")
    assert {n: (tmp_path / n).read_bytes() for n in first} == first
    assert (tmp_path / "second.c.aaaref.c").read_bytes() != first["first.c.aaaref.c"]
    assert (tmp_path / "sub" / "third.c.aaaref.c").exists() and not (tmp_path / "third.c.aaaref.c").exists()
    for log in ("first.c", "second.c", "sub/third.c"):
        results = replay.check(tmp_path / log, "c")
        assert all(r.identical and not r.mixed for r in results), log


@pytest.mark.parametrize("name", ["fifo.c", "fifo.c.json", "fifo.c.aaaref.c"])
def test_an_upload_onto_a_fifo_is_refused_before_the_run(tmp_path, name):
    init_workdir(tmp_path)
    os.mkfifo(tmp_path / name)
    before = snapshot(tmp_path)
    code, out, err = rpl("run", "--workdir", str(tmp_path), *SHORT, "--out", "fifo.c", cwd=tmp_path, timeout=60)
    assert code == EXIT_REFUSED, (out, err)
    assert name in one_line(err) and "not a regular file" in err and out == ""
    assert snapshot(tmp_path) == before and (tmp_path / name).exists()
