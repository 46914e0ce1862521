"""The second hostile probe of issue 23 (notes/probe2.md): each failure
class it found in scope, as the user meets it (the CLI through a
subprocess, with a timeout: a hang fails the test)."""

import json
import os
import subprocess
import sys

import pytest

from nsklab.host.cli import main  # imported at collection, as the other edge tests
from nsklab.host.lab.pc import init_workdir
from tests.host.cli_helpers import copy_set, one_line, read_only, rpl

EXIT_REFUSED = 2
SHORT = ["--cycles", "1", "--freq", "1", "--amp", "0.3"]
HUGE = "1" + "0" * 5000  # past Python's 4300-digit int() limit
BIG = "1" + "0" * 400  # past a float's range


@pytest.fixture(scope="module")
def uploaded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("uploaded")
    code, out, err = rpl("run", "--workdir", str(folder), *SHORT, "--save", "0", cwd=folder)
    assert code == 0, err
    return folder


# -- S15, S16: numbers no float holds, in every JSON and TOML reader -------------------------------


@pytest.mark.parametrize("digits", [HUGE, BIG])
@pytest.mark.parametrize("option", ["--plant-friction", "--friction-params"])
def test_a_friction_file_with_a_number_of_many_digits_is_one_line(tmp_path, digits, option):
    (tmp_path / "p.json").write_text('{"link1": {"fc": ' + digits + "}}")
    code, out, err = rpl("run", "--workdir", str(tmp_path), option, "p.json", *SHORT, "--no-upload", cwd=tmp_path)
    assert code == EXIT_REFUSED, (out, err)
    assert "p.json" in one_line(err)


def test_a_friction_value_just_past_a_floats_range_is_one_line(tmp_path):
    (tmp_path / "p.json").write_text('{"link1": {"fc": {"value": 2' + "0" * 308 + "}}}")  # 309 digits, 2e308
    code, out, err = rpl("run", "--workdir", str(tmp_path), "--plant-friction", "p.json", *SHORT, "--no-upload",
                         cwd=tmp_path)  # fmt: skip
    assert code == EXIT_REFUSED and "p.json" in one_line(err), (out, err)


def test_a_sidecar_with_a_number_of_thousands_of_digits_is_one_line(uploaded, tmp_path):
    folder = copy_set(uploaded, tmp_path / "set")
    sidecar = folder / "aaact.c.json"
    sidecar.write_text(sidecar.read_text().replace('"save_mode": 0', f'"save_mode": {HUGE}'))
    code, out, err = rpl("replay", "aaact.c", cwd=folder)
    assert code == EXIT_REFUSED, (out, err)
    assert "aaact.c.json" in one_line(err)


def test_a_traj_note_with_a_number_of_thousands_of_digits_is_one_line(tmp_path):
    init_workdir(tmp_path)
    (tmp_path / "traj.tra.json").write_text('{"points": ' + HUGE + "}")
    code, out, err = rpl("run", "--workdir", str(tmp_path), "--traj", "traj.tra", "--cycles", "1", "--no-upload",
                         cwd=tmp_path)  # fmt: skip
    assert code == EXIT_REFUSED, (out, err)
    assert "traj.tra.json" in one_line(err)


def test_a_chunk_with_a_number_of_thousands_of_digits_is_recomputed(tmp_path):
    (tmp_path / "s.toml").write_text("[base]\ncycles = 1\nfreq = 1\n[grid]\namp = [0.1, 0.2]\n")
    args = ["sweep", "s.toml", "--out", "runs", "--workers", "1"]
    code, _, err = rpl(*args, cwd=tmp_path)
    assert code == 0, err
    first = (tmp_path / "runs" / "results.csv").read_bytes()
    chunk = sorted((tmp_path / "runs" / "chunks").iterdir())[0]
    chunk.write_text(chunk.read_text().replace('"rows": [', f'"rows": [{HUGE}, ', 1))
    code, _, err = rpl(*args, "--resume", cwd=tmp_path)
    assert code == 0, err
    assert "Traceback" not in err and "recomputes 1 chunk" in err
    assert (tmp_path / "runs" / "results.csv").read_bytes() == first


@pytest.mark.parametrize("kind", ["spec", "plan"])
def test_toml_with_a_number_of_thousands_of_digits_is_one_line(tmp_path, kind):
    if kind == "spec":
        (tmp_path / "s.toml").write_text(f"[base]\ncycles = {HUGE}\n")
        code, out, err = rpl("sweep", "s.toml", "--out", "runs", cwd=tmp_path)
    else:
        (tmp_path / "p.toml").write_text(f'[[fault]]\ntarget = "dac2"\nkind = "bias"\nvalue = {HUGE}\n')
        code, out, err = rpl("run", "--workdir", str(tmp_path), "--faults", "p.toml", *SHORT, cwd=tmp_path)
    assert code == EXIT_REFUSED, (out, err)
    assert ".toml" in one_line(err)
    assert not (tmp_path / "runs").exists() and not (tmp_path / "aaact.c").exists()


# -- S1, S3: outside reads ----------------------------------------------------------------------------


def test_the_traj_note_is_never_read_through_a_symlink_out_of_the_working_folder(tmp_path):
    work = tmp_path / "w"
    init_workdir(work)
    (tmp_path / "secret.json").write_text('{"points": 1000}')
    (work / "traj.tra.json").unlink()
    (work / "traj.tra.json").symlink_to(tmp_path / "secret.json")
    code, out, err = rpl("run", "--cycles", "1", "--traj", "traj.tra", "--no-upload", cwd=work)
    assert code == EXIT_REFUSED, (out, err)
    assert "traj.tra.json" in one_line(err) and "leads outside" in err


def test_a_grid_traj_outside_the_working_folder_is_never_opened(tmp_path):
    init_workdir(tmp_path)
    (tmp_path / "s.toml").write_text('[base]\ncycles = 1\n[grid]\ntraj = ["/etc/hostname"]\n')
    code, out, err = rpl("sweep", "s.toml", "--out", "o", "--workers", "1", cwd=tmp_path)
    assert code == EXIT_REFUSED, (out, err)
    assert "traj /etc/hostname: leads outside the working folder" in one_line(err)
    assert not (tmp_path / "o").exists()


# -- S4: Ctrl-C ends rpl report, a sweep in this process, oneshot (exit 130, nothing half-made kept) ---


def interrupt_when(args, cwd, ready, timeout=120):
    """Start `rpl args`, send SIGINT once `ready()` holds, return (status, stderr)."""
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-m", "nsklab.host.cli", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.time() + timeout
    while not ready(proc) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, err


def test_ctrl_c_in_rpl_report_ends_it_with_130_and_no_report(tmp_path):
    def first_done(proc):
        return proc.stdout.readline().startswith("[1/")

    code, err = interrupt_when(["report", "--out", "rep", "--cycles", "1"], tmp_path, first_done)
    assert code == 130, err
    assert "interrupted" in one_line(err)
    assert not (tmp_path / "rep" / "report.md").exists() and not list(tmp_path.glob("rpl-internal-error-*"))


def test_ctrl_c_in_a_sweep_in_this_process_keeps_no_interrupted_row(tmp_path):
    (tmp_path / "s.toml").write_text("[base]\ncycles = 300\nfreq = 1\n[grid]\namp = [0.1, 0.2]\n")
    args = ["sweep", "s.toml", "--out", "o", "--workers", "1"]
    code, err = interrupt_when(args, tmp_path, lambda proc: (tmp_path / "o" / "chunks").is_dir())
    assert code == 130, err
    assert not (tmp_path / "o" / "results.csv").exists()
    chunks = tmp_path / "o" / "chunks"  # absent when no chunk was done: an interrupted sweep leaves no empty folder
    assert not chunks.exists() or all("interrupted" not in p.read_text() for p in chunks.iterdir())
    code, _, err = rpl(*args, "--resume", cwd=tmp_path)
    assert code == 0, err
    rows = (tmp_path / "o" / "results.csv").read_text().splitlines()[1:]
    assert len(rows) == 2 and all(row.endswith(",ok") for row in rows)


def test_a_run_of_the_report_cut_by_ctrl_c_ends_the_report(tmp_path, monkeypatch, capsys):
    """The engine ends a run at Ctrl-C between two ticks (result.interrupted):
    the report stops there, it does not draw the cut run (exit 70 before)."""
    import dataclasses

    from nsklab.host.analysis import report

    real, calls = report.run, []

    def run(spec):
        calls.append(spec)
        result = real(dataclasses.replace(spec, cycles=1, warmup_cycles=0))
        result.interrupted = len(calls) == 2
        return result

    monkeypatch.setattr(report, "run", run)
    assert main(["report", "--out", str(tmp_path / "rep"), "--cycles", "1"]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert len(calls) == 2 and not (tmp_path / "rep" / "report.md").exists()


# -- S8, O8: a record's arrays are judged by their headers before numpy allocates them ----------------


def rewrite_record(folder, arrays: dict, raw: dict | None = None):
    """The set's record replaced by `arrays` (and `raw` members: name -> bytes), its hashes fixed."""
    import hashlib
    import io
    import zipfile

    import numpy as np

    path = folder / "aaact.c.rec.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, a in arrays.items():
            buffer = io.BytesIO()
            np.save(buffer, a, allow_pickle=True)
            z.writestr(f"{name}.npy", buffer.getvalue())
        for name, data in (raw or {}).items():
            z.writestr(name, data)
    info = json.loads((folder / "aaact.c.json").read_text())
    info["record_sha256"] = info["sha256"]["aaact.c.rec.npz"] = hashlib.sha256(path.read_bytes()).hexdigest()
    (folder / "aaact.c.json").write_text(json.dumps(info))


def record_arrays(folder) -> dict:
    import numpy as np

    with np.load(folder / "aaact.c.rec.npz") as z:
        return {name: z[name] for name in z.files}


def test_a_record_header_claiming_a_huge_shape_is_refused_before_any_allocation(uploaded, tmp_path):
    import io

    import numpy as np

    folder = copy_set(uploaded, tmp_path / "set")
    arrays = record_arrays(folder)
    del arrays["positions"]
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<i4", "fortran_order": False, "shape": (1_500_000_000, 2)})
    rewrite_record(folder, arrays, {"positions.npy": header.getvalue() + bytes(1 << 20)})
    import resource

    def small_memory():  # 2 GiB of address space: an 11 GiB allocation would fail, not be refused
        resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))

    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "replay", "aaact.c"], cwd=folder,
                          capture_output=True, text=True, timeout=120, preexec_fn=small_memory)  # fmt: skip
    assert done.returncode == EXIT_REFUSED, done.stderr
    line = one_line(done.stderr)
    assert "aaact.c.rec.npz" in line and "claims shape (1500000000, 2)" in line and "MemoryError" not in line


@pytest.mark.parametrize("damage", ["objects", "short snapshot"])
def test_a_record_with_objects_or_a_cut_snapshot_is_one_line_naming_it(uploaded, tmp_path, damage):
    import numpy as np

    folder = copy_set(uploaded, tmp_path / "set")
    arrays = record_arrays(folder)
    if damage == "objects":
        arrays["positions"] = np.array([[1, 2]], dtype=object)
    else:
        arrays["snapshot"] = arrays["snapshot"][:100]
    rewrite_record(folder, arrays)
    code, out, err = rpl("replay", "aaact.c", cwd=folder)
    assert code == EXIT_REFUSED, (out, err)
    line = one_line(err)
    assert "aaact.c.rec.npz" in line and ("Python objects" in line or "snapshot is 100 bytes" in line), line


# -- S5, S6, S7, S12, S13: the shell never loses a run silently ------------------------------------------

F12_SCRIPT = "wait 5 s\nkey F12\nwait until idle\n"


def shell_script(folder, capsys, *extra, script=F12_SCRIPT):
    (folder / "s.rpl").write_text(script)
    status = main(["shell", "--script", str(folder / "s.rpl"), "--workdir", str(folder), *extra])
    return status, capsys.readouterr()


def full_disk_in(*folders):
    real = os.fsync

    def fsync(fd):
        if any(os.readlink(f"/proc/self/fd/{fd}").startswith(os.fspath(f)) for f in folders):
            raise OSError(28, "No space left on device")
        return real(fd)

    return fsync


@pytest.mark.parametrize(("full", "status"), [("work", 4), ("everywhere", 6)])
def test_a_script_whose_upload_fails_exits_as_rpl_run_does(tmp_path, monkeypatch, capsys, full, status):
    import tempfile

    work, temp = tmp_path / "w", tmp_path / "temp"
    init_workdir(work)
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", os.fspath(temp))
    monkeypatch.setattr(os, "fsync", full_disk_in(work, *([temp] if full == "everywhere" else [])))
    code, out = shell_script(work, capsys)
    assert code == status, out.out
    assert ("lost" if status == 6 else "kept in") in out.out
    assert len(list(temp.glob("rpl-rescue-*.npz"))) == (1 if status == 4 else 0)


@pytest.mark.parametrize(
    ("saveto", "words"),
    [("traj.tra.json", "is an input of this session"), ("s.rpl", "is an input of this session"),
     ("aaact.c.json", "is the name of a sidecar"), ("..", "inside the working folder")],
)  # fmt: skip
def test_a_saveto_the_upload_may_not_take_is_refused_before_tests_run(tmp_path, capsys, saveto, words):
    init_workdir(tmp_path)
    (tmp_path / "aaa.c").write_text(f"0.8 0.2 0.8 0.2 2 5 c:\\robot\\zhu\\{saveto}\n")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.name != "s.rpl"}
    code, out = shell_script(tmp_path, capsys)
    assert code == 0, out.out
    assert "press F12" not in out.out  # refused when test() reads aaa.c, before its run
    assert any(line.startswith("test: ") and words in line for line in out.out.splitlines()), out.out
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.name != "s.rpl"}
    assert after == before and (tmp_path / "s.rpl").read_text() == F12_SCRIPT


def test_a_recording_into_a_read_only_folder_is_refused_before_the_session(tmp_path, monkeypatch, capsys):

    init_workdir(tmp_path / "w")
    ro = tmp_path / "ro"
    ro.mkdir()
    read_only(monkeypatch, ro)
    code, out = shell_script(tmp_path / "w", capsys, "--record", str(ro / "r.rpl"))
    assert code == EXIT_REFUSED
    assert "read-only" in one_line(out.err) and out.out == ""  # nothing ran
    assert not list((tmp_path / "w").glob("aaact.c*"))


# -- S10, S11: an upload never replaces or mixes another set ---------------------------------------------


@pytest.mark.parametrize("name", ["aaact.c.json", "aaact.c.rec.npz", "other.c.aaaref.c"])
def test_an_upload_named_as_a_member_of_a_set_is_refused_before_the_run(uploaded, tmp_path, name):
    folder = copy_set(uploaded, tmp_path / "set")
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    code, out, err = rpl("run", *SHORT, "--out", name, cwd=folder)
    assert code == EXIT_REFUSED, (out, err)
    assert f"{name}: is the name of" in one_line(err) and "choose another name" in err
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_an_upload_whose_name_differs_in_case_has_its_own_table(uploaded, tmp_path):
    folder = copy_set(uploaded, tmp_path / "set")
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    code, out, err = rpl("run", "--cycles", "1", "--freq", "0.5", "--amp", "0.3", "--out", "AAACT.C", cwd=folder)
    assert code == 0, err
    assert "table in AAACT.C.aaaref.c" in out
    assert all((folder / n).read_bytes() == b for n, b in before.items())
    for log in ("aaact.c", "AAACT.C"):
        code, out, err = rpl("replay", log, cwd=folder)
        assert code == 0, (log, out, err)


# -- S2, S14: rpl diff never calls two different sets the same -------------------------------------------


def test_diff_of_two_uploads_whose_saved_records_differ_is_a_divergence(tmp_path, capsys):
    """Two uploads of one session: the ticks the shorter record holds agree,
    the records saved later do not (exit 0 'no divergence' before)."""
    init_workdir(tmp_path)
    script = ("wait 5 s\nkey F12\nwait until idle\ntype upload first.c\nwait until idle\n"
              "type set VF_CYCNUM 2\ntype test\nwait 5 s\nkey F12\nwait until idle\n"
              "type upload second.c\nwait until idle\n")  # fmt: skip
    code, out = shell_script(tmp_path, capsys, script=script)
    assert code == 0, (out.out[-2000:], out.err)
    code, out, err = rpl("diff", "first.c", "second.c", "--json", cwd=tmp_path)
    assert code == 1, (out, err)
    report = json.loads(out)
    assert report["first"] is not None and report["first"]["stage"] == "saved record"
    assert isinstance(report["first"]["record"], int) and report["first"]["tick"] >= 0


def test_diff_of_a_mixed_set_says_so_and_exits_1(uploaded, tmp_path):
    folder = copy_set(uploaded, tmp_path / "set")
    code, out, err = rpl("run", "--cycles", "1", "--freq", "0.5", "--amp", "0.3", "--save", "0", "--out", "c.c",
                         cwd=folder)  # fmt: skip
    assert code == 0, err
    (folder / "m.c").write_bytes((folder / "aaact.c").read_bytes())
    for suffix in (".json", ".rec.npz", ".aaaref.c"):
        (folder / f"m.c{suffix}").write_bytes((folder / f"c.c{suffix}").read_bytes())
    code, out, err = rpl("diff", "aaact.c", "m.c", cwd=folder)
    assert code == 1, (out, err)
    assert "MIXED SET OR EDITED FILE" in out and "B's aaact.c is not the text its sidecar was written with" in out


# -- the probe's smaller findings: each message names its source, in the project's words ------------------


def test_other_findings_are_one_line_in_the_projects_words(uploaded, tmp_path):
    folder = copy_set(uploaded, tmp_path / "set")
    (tmp_path / "ff").write_text("a file")
    (tmp_path / "u.toml").write_text("[base]\ncycles = 1\n[random]\nn = 2\namp = {uniform = [1, 0]}\n")
    (tmp_path / "date.toml").write_text('[[fault]]\ntarget = "dac2"\nkind = "bias"\nvalue = 5\nat = 1979-05-27\n')
    (tmp_path / "s.rpl").write_text("wait 1 ticks\n")
    cases = [
        (["replay", "nosuch.c"], "nosuch.c: no such file"),  # O22
        (["replay", "aaact.c", "--controller", "PD"], "belong to --lab"),  # O15
        (["report", "--out", ""], "--out ''"),  # O23
        (["identify", "thesis", "--noise", "1000"], "from 0 to below 1000"),  # O21
        (["sweep", str(tmp_path / "u.toml"), "--out", str(tmp_path / "o")], "amp: uniform needs finite a <= b"),  # O7
        (["run", "--workdir", str(tmp_path), "--faults", "date.toml", *SHORT], "1979-05-27 (a TOML date)"),  # O9
        (["shell", "--script", str(tmp_path / "s.rpl"), "--workdir", str(tmp_path / "ff")], "not a folder"),  # O18
    ]
    for args, words in cases:
        code, out, err = rpl(*args, cwd=folder)
        assert code == EXIT_REFUSED, (args, out, err)
        line = one_line(err)
        assert words in line and "Errno" not in line and "datetime" not in line, (args, line)
    assert not (tmp_path / "o").exists()


def test_a_lab_log_value_beyond_float32_is_refused_by_line_without_numpy_warnings(uploaded, tmp_path):
    folder = copy_set(uploaded, tmp_path / "set")
    lines = (folder / "aaact.c").read_text().splitlines(keepends=True)
    fields = lines[5].split()
    fields[1] = "1e39"
    lines[5] = " ".join(fields) + "\n"
    (folder / "aaact.c").write_text("".join(lines))
    code, out, err = rpl("replay", "--lab", "aaact.c", cwd=folder)
    assert code == EXIT_REFUSED, (out, err)
    assert "aaact.c:6:" in one_line(err) and "beyond float32" in err and "Warning" not in err


def test_oneshot_on_a_log_of_one_record_is_one_line_without_numpy_warnings(uploaded, tmp_path):
    folder = copy_set(uploaded, tmp_path / "set")
    (folder / "aaact.c").write_text((folder / "aaact.c").read_text().splitlines(keepends=True)[0])
    code, out, err = rpl("identify", "oneshot", "--from-log", "aaact.c", cwd=folder)
    assert code == EXIT_REFUSED, (out, err)
    assert "too short" in one_line(err) and "Warning" not in err


def test_a_script_that_quits_early_says_what_it_does_not_run(tmp_path, capsys):
    init_workdir(tmp_path)
    code, out = shell_script(tmp_path, capsys, script="type quit\nwait 1 s\nexpect VF_kp1 == 2040\n")
    assert code == 0
    assert "quit: the script ends here; its 2 later line(s) are not run" in out.out


def test_the_shell_in_a_folder_it_cannot_write_refuses_test_before_its_run(tmp_path, monkeypatch, capsys):
    """S6: a read-only working folder (os.access says so, as on a read-only
    mount): test() refuses when it reads aaa.c, before the 7 saved cycles
    it could not upload."""
    init_workdir(tmp_path)
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: False if os.fspath(p) == os.fspath(tmp_path) and
                        mode & os.W_OK else real(p, mode, **kw))  # fmt: skip
    code, out = shell_script(tmp_path, capsys)
    assert code == 0, out.out
    assert "press F12" not in out.out
    assert "cannot be written (make it writable, or name a file in another folder)" in out.out


def test_a_dask_scheduler_that_does_not_answer_is_not_a_file_error(tmp_path, monkeypatch, capsys):
    distributed = pytest.importorskip("distributed")

    def client(address, *args, **kwargs):
        raise OSError(f"Timed out trying to connect to {address} after 30 s")

    monkeypatch.setattr(distributed, "Client", client)
    (tmp_path / "s.toml").write_text("[base]\ncycles = 1\n")
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--dask", "nowhere:1"]) == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith("rpl: --dask nowhere:1: no scheduler answers") and "disk" not in line


@pytest.mark.parametrize("text", ["1_000", "\uff15", "\u0663"])
def test_the_shell_reads_numbers_as_cs_atof_does(tmp_path, capsys, text):
    """O4: `set VF_kp1 1_000` wrote 1000 and a full-width 5 wrote 5; the lab
    PC's C reads neither as that number: refused, the variable unchanged."""
    init_workdir(tmp_path)
    script = f"wait 1 ticks\ntype set VF_kp1 {text}\nwait 1 ticks\nexpect VF_kp1 == 2040\n"
    code, out = shell_script(tmp_path, capsys, script=script)
    assert code == 0, out.out
    assert "must be a number, got" in out.out and "(C's decimal form" in out.out


def test_the_shells_payload_takes_the_tables_range(tmp_path, capsys):
    """O11: the shell stopped at 50 kg where rpl run takes 100."""
    init_workdir(tmp_path)
    code, out = shell_script(tmp_path, capsys, script="wait 1 ticks\ntype payload 51\ntype payload 101\n")
    assert code == 0, out.out
    assert "payload 51 kg at the end effector" in out.out and "payload must be 0 to 100 kg, got 101" in out.out


def test_the_shells_upload_never_replaces_a_member_of_another_set(tmp_path, capsys):
    """S10 in the shell: `upload aaact.c.json` replaced aaact.c's sidecar."""
    init_workdir(tmp_path)
    script = F12_SCRIPT + "type upload aaact.c.json\nwait until idle\ntype upload aaact.c.rec.npz\nwait until idle\n"
    code, out = shell_script(tmp_path, capsys, script=script)
    assert code == 0, out.out
    assert out.out.count("is the name of a") == 2
    assert not list(tmp_path.glob("aaact.c.json.*")) and not list(tmp_path.glob("aaact.c.rec.npz.*"))
    code, out, err = rpl("replay", "aaact.c", cwd=tmp_path)
    assert code == 0, (out, err)


def test_the_shells_controller_takes_a_laws_flag_only(tmp_path, capsys):
    """O27: `controller 42` (no law: zero torque) was taken; rpl run refuses it without --raw."""
    init_workdir(tmp_path)
    code, out = shell_script(tmp_path, capsys, script="wait 1 ticks\ntype controller 42\ntype controller 2\n")
    assert code == 0, out.out
    assert "controller '42' is no control law" in out.out and "'set VF_controlflag 42' writes it" in out.out
    assert "controller ACD (VF_controlflag = 2)" in out.out


@pytest.mark.parametrize("out", [" ", "x/"])
def test_an_upload_name_that_is_no_file_name_is_refused(tmp_path, out):
    """O28: --out ' ' wrote ' ' and ' .json'; --out x/ wrote a file x."""
    code, stdout, err = rpl("run", "--workdir", str(tmp_path), *SHORT, "--out", out, cwd=tmp_path)
    assert code == EXIT_REFUSED, (stdout, err)
    assert "give a file name for the upload" in one_line(err)
    assert list(tmp_path.iterdir()) == []


def test_an_output_never_replaces_a_fifo_and_a_folder_is_refused_before_the_work(tmp_path, monkeypatch, capsys):
    """O29, O30: a FIFO named report.md was replaced by a file; a folder of
    that name was found after all the report's runs."""
    from nsklab.host.analysis import report

    ran = []
    monkeypatch.setattr(report, "_runs", lambda *a: ran.append(a) or {})
    for kind in ("fifo", "folder"):
        out = tmp_path / kind
        out.mkdir()
        os.mkfifo(out / "report.md") if kind == "fifo" else (out / "report.md").mkdir()
        assert main(["report", "--out", str(out), "--cycles", "1"]) == EXIT_REFUSED
        line = one_line(capsys.readouterr().err)
        assert "report.md: is a " in line and "an output never replaces one" in line
    assert ran == [] and (tmp_path / "fifo" / "report.md").is_fifo()
    (tmp_path / "s.toml").write_text("[base]\ncycles = 1\nfreq = 1\n")
    (tmp_path / "runs").mkdir()
    os.mkfifo(tmp_path / "runs" / "sweep.json")
    code, out, err = rpl("sweep", "s.toml", "--out", "runs", "--workers", "1", cwd=tmp_path, timeout=60)
    assert code == EXIT_REFUSED and "sweep.json: is a FIFO" in one_line(err), (out, err)
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["sweep.json"]


def test_a_script_says_a_fifo_is_no_regular_file_and_a_dropped_recording(tmp_path, capsys):
    """O16: `expect file ff records 1` on a FIFO said 'no such file'; O19:
    a recording dropped at a failing expect went unsaid."""
    init_workdir(tmp_path)
    os.mkfifo(tmp_path / "ff")
    code, out = shell_script(tmp_path, capsys, "--record", str(tmp_path / "r.rpl"),
                             script="wait 1 ticks\nexpect file ff records 1\n")  # fmt: skip
    assert code == 1
    assert "FAILS, it is not a regular file" in out.out
    assert "--record" in out.out and "not written: the script stopped at its failing expect" in out.out


def test_points_with_the_sine_is_refused_not_ignored(tmp_path):
    """O24: `rpl run --points 2503 --traj sin` ran 2499 points without a word."""
    code, out, err = rpl("run", "--workdir", str(tmp_path), "--points", "2000", "--traj", "sin", "--dry-run",
                         cwd=tmp_path)  # fmt: skip
    assert code == EXIT_REFUSED, (out, err)
    assert "--points is VI_PTS of a traj.tra file" in one_line(err)


def test_diff_takes_the_save_mode_its_message_offers(tmp_path):
    """O1: rpl diff said 'give --save-mode' and refused --save-mode."""
    code, out, err = rpl("run", "--workdir", "w", *SHORT, "--save", "5", cwd=tmp_path)  # 3 columns: modes 1, 3, 5
    assert code == 0, err
    lab = tmp_path / "lab"
    lab.mkdir()
    for name in ("a.c", "b.c"):
        (lab / name).write_bytes((tmp_path / "w" / "aaact.c").read_bytes())
    code, out, err = rpl("diff", "lab/a.c", "lab/b.c", cwd=tmp_path)
    assert code == EXIT_REFUSED and "give --save-mode" in one_line(err), (out, err)
    code, out, err = rpl("diff", "lab/a.c", "lab/b.c", "--save-mode", "5", cwd=tmp_path)
    assert code == 0, (out, err)
    code, out, err = rpl("diff", "lab/a.c", "lab/b.c", "--save-mode", "42", cwd=tmp_path)
    assert code == EXIT_REFUSED and "--save-mode 42" in one_line(err), (out, err)


@pytest.mark.parametrize(("setting", "option"), [("VI_PTS=-1", "--points"), ("VF_controlflag=42", "--controller")])
def test_a_setting_the_run_writes_over_is_refused_not_lost(tmp_path, setting, option):
    """O10: --set VI_PTS=-1 or VF_controlflag=42 ran as if unset (the run's own write came after)."""
    code, out, err = rpl("run", "--workdir", str(tmp_path), "--set", setting, "--dry-run", cwd=tmp_path)
    assert code == EXIT_REFUSED, (out, err)
    line = one_line(err)
    assert f"--set {setting}: the run writes {setting.split('=')[0]} = " in line and option in line


def test_a_sweeps_setting_the_run_writes_over_is_refused_before_it_runs(tmp_path):
    (tmp_path / "s.toml").write_text("[base]\ncycles = 1\nset = {VF_controlflag = 42}\n")
    code, out, err = rpl("sweep", "s.toml", "--out", "o", "--workers", "1", cwd=tmp_path)
    assert code == EXIT_REFUSED, (out, err)
    assert "s.toml: row 0: VF_controlflag=42: the run writes VF_controlflag" in one_line(err)
    assert not (tmp_path / "o").exists()


def test_init_on_a_full_disk_leaves_no_partial_working_set(tmp_path, monkeypatch, capsys):
    """O12: `rpl init sub` on a full disk left aaa.c, address.c, addresss.c (no traj.tra)."""
    real = os.fsync
    count = []

    def fsync(fd):  # the disk fills at the fourth file
        count.append(fd)
        if len(count) >= 4:
            raise OSError(28, "No space left on device")
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    assert main(["init", str(tmp_path / "sub")]) == 5
    assert "the disk is full" in one_line(capsys.readouterr().err)
    assert not (tmp_path / "sub").exists()


def test_an_addresss_c_without_a_declaration_is_refused_not_ignored(tmp_path):
    """O26: binary bytes as addresss.c ran with the firmware's defaults, exit 0."""
    init_workdir(tmp_path)
    (tmp_path / "addresss.c").write_bytes(b"\x00\x01\x02" * 100)
    code, out, err = rpl("run", "--workdir", str(tmp_path), *SHORT, "--no-upload", cwd=tmp_path)
    assert code == EXIT_REFUSED, (out, err)
    assert "addresss.c: no declaration in it" in one_line(err)


# -- S1 in sweeps, S14 and O32 with an earlier generation's files, O33 ---------------------------------------


def test_a_sweeps_traj_note_is_never_read_through_a_symlink_out(tmp_path):
    work = tmp_path / "w"
    init_workdir(work)
    (work / "st.tra").write_bytes((work / "traj.tra").read_bytes())
    (tmp_path / "sj.json").write_text('{"points": 1000}')
    (work / "st.tra.json").symlink_to(tmp_path / "sj.json")
    (work / "s.toml").write_text('[base]\ncycles = 1\ntraj = "st.tra"\n')
    code, out, err = rpl("sweep", "s.toml", "--out", "o", "--workers", "1", cwd=work)
    assert code == EXIT_REFUSED, (out, err)
    assert "st.tra.json" in one_line(err) and "leads outside" in err
    assert not (work / "o").exists()


@pytest.fixture(scope="module")
def two_generations(tmp_path_factory):
    folder = tmp_path_factory.mktemp("generations")
    for amp in ("0.3", "0.2"):
        code, out, err = rpl("run", "--workdir", str(folder), "--cycles", "1", "--freq", "1", "--amp", amp,
                             "--save", "0", cwd=folder)  # fmt: skip
        assert code == 0, err
    assert (folder / "aaact.c.1").exists()
    return folder


@pytest.mark.parametrize("older", ["aaact.c.json", "aaaref.c"])
def test_diff_and_replay_call_a_set_with_an_earlier_generations_file_mixed(two_generations, tmp_path, older):
    folder = copy_set(two_generations, tmp_path / "set")
    copy_set(two_generations, tmp_path / "clean")
    old = {"aaact.c.json": "aaact.c.1.json", "aaaref.c": "aaaref.c.1"}[older]
    (folder / older).write_bytes((folder / old).read_bytes())
    code, out, err = rpl("diff", "aaact.c", str(tmp_path / "clean" / "aaact.c"), cwd=folder)
    assert code == 1, (out, err)
    assert "MIXED SET OR EDITED FILE" in out
    code, out, err = rpl("replay", "aaact.c", cwd=folder)
    assert code == 1, (out, err)  # O32: a mixed set is exit 1, as the README's table says
    assert "MIXED SET OR EDITED FILE" in out


def test_a_sweep_into_an_empty_out_is_refused(tmp_path):
    (tmp_path / "s.toml").write_text("[base]\ncycles = 1\n")
    code, out, err = rpl("sweep", "s.toml", "--out", "", cwd=tmp_path)
    assert code == EXIT_REFUSED and "needs --out DIR" in one_line(err), (out, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_an_upload_never_replaces_the_friction_file_the_run_reads_nor_the_history(tmp_path, capsys):
    """S13: --out p.json over the --friction-params it read, or `upload .rpl_history`, moved the input aside."""
    init_workdir(tmp_path)
    (tmp_path / "p.json").write_text('{"link1": {"fc": 2.0}}')
    for option in ("--friction-params", "--plant-friction"):
        code, out, err = rpl("run", "--workdir", str(tmp_path), option, "p.json", *SHORT, "--out", "p.json",
                             cwd=tmp_path)  # fmt: skip
        assert code == EXIT_REFUSED and "is an input of this session" in one_line(err), (out, err)
    assert (tmp_path / "p.json").read_text() == '{"link1": {"fc": 2.0}}' and not (tmp_path / "p.json.1").exists()
    (tmp_path / ".rpl_history").write_text("\n# x\n+status\n")
    code, out = shell_script(tmp_path, capsys, script=F12_SCRIPT + "type upload .rpl_history\nwait until idle\n")
    assert code == 0 and ".rpl_history: is an input of this session" in out.out
    assert (tmp_path / ".rpl_history").read_text() == "\n# x\n+status\n"


@pytest.mark.parametrize("setting, said", [("plant.drive.c2r=1e9", "plant.drive.c2r"),
                                           ("plant.drive.dac_max=0", "plant.drive.dac_max"),
                                           ("plant.drive.tau1_max=1e300", "plant.drive.tau1_max"),
                                           ("plant.drive.driver_period=1", "plant.drive.driver_period")])  # fmt: skip
def test_the_drives_values_keep_their_physical_ranges(tmp_path, setting, said):
    """O31: a drive value 100 times off its seed value is a typo, refused before
    anything runs; driver_period, which the model does not use, is no setting."""
    code, _, err = rpl("run", "--dry-run", "--set", setting, cwd=tmp_path)
    assert code == EXIT_REFUSED and said in one_line(err), err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("given", [["--amp", "0.3"], ["--freq", "1"], ["--amp", "0.3", "--freq", "1"]])
def test_the_sines_shape_with_another_trajectory_is_said_not_ignored(tmp_path, given):
    code, _, err = rpl("run", "--dry-run", "--traj", "circle", *given, cwd=tmp_path)
    assert code == EXIT_REFUSED and "--traj circle" in one_line(err) and given[0] in err, err
    code, _, err = rpl("run", "--dry-run", "--traj", "circle", cwd=tmp_path)
    assert code == 0, err


def test_a_logs_record_and_table_are_never_read_through_a_link_out_of_its_folder(tmp_path):
    """Probe 3, P1 and P2: rpl replay followed the record, rpl diff the second
    log's aaaref.c, through a symlink out of the log's folder."""
    work = tmp_path / "w"
    work.mkdir()
    code, _, err = rpl("run", "--cycles", "1", "--freq", "1", "--amp", "0.3", cwd=work)
    assert code == 0, err
    lab2 = work / "lab2"
    lab2.mkdir()
    for name in ("aaact.c", "aaact.c.json", "aaact.c.rec.npz"):
        (lab2 / name).write_bytes((work / name).read_bytes())
    (tmp_path / "out_aaaref.c").write_bytes((work / "aaaref.c").read_bytes())
    (lab2 / "aaaref.c").symlink_to(tmp_path / "out_aaaref.c")
    code, _, err = rpl("diff", "aaact.c", "lab2/aaact.c", cwd=work)
    assert code == EXIT_REFUSED and "leads outside" in one_line(err) and "aaaref.c" in err, err
    (tmp_path / "rec.npz").write_bytes((work / "aaact.c.rec.npz").read_bytes())
    (work / "aaact.c.rec.npz").unlink()
    (work / "aaact.c.rec.npz").symlink_to(tmp_path / "rec.npz")
    code, _, err = rpl("replay", "aaact.c", cwd=work)
    assert code == EXIT_REFUSED and "leads outside" in one_line(err) and "rec.npz" in err, err


def test_the_shell_with_standard_input_closed_says_so(tmp_path):
    """Probe 3, P3: `rpl shell <&-` was exit 70 (prompt-toolkit on a None stdin)."""
    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "shell", "--speed", "max", "--workdir",
                           str(tmp_path)], capture_output=True, text=True, timeout=60,
                          preexec_fn=lambda: os.close(0))  # fmt: skip
    assert done.returncode == EXIT_REFUSED and "standard input is closed" in one_line(done.stderr), done.stderr


def test_a_piped_line_too_long_is_dropped_at_once_and_the_next_runs(tmp_path):
    """Probe 3, P4: a 100 kB piped line kept the shell busy for minutes (prompt-
    toolkit's work per character grows with the line); now it is read no further
    than its end, said once, and the next line is answered."""
    from nsklab.host.shell import MAX_LINE

    lines = "x" * (3 * 10**6) + "\nspeed max\nquit\n"
    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "shell", "--speed", "1", "--workdir",
                           str(tmp_path)], input=lines, capture_output=True, text=True, timeout=120)  # fmt: skip
    screen = done.stdout + done.stderr
    assert done.returncode == 0, screen[-2000:]
    assert f"at most {MAX_LINE} characters" in screen and "speed max" in screen and "bye:" in screen, screen[-2000:]
