"""Lab logs as the lab wrote them: sessions run the lab's way (test(), F12
during a PD cycle), uploaded by the project and by the seed's own
Upload_Table1() (tests/seed/upload_seed.c) on the same firmware memory; the
project's readers against the seed's read_parameter(); `rpl replay --lab` on
the seed-written files."""

import shutil

import numpy as np
import pytest

from nsklab import traj
from nsklab.host.analysis.lab_replay import check_lab
from nsklab.host.cli import main
from nsklab.host.core.controllers import KEY_F12, KEY_STAY, KEY_ZERO
from nsklab.host.core.runner import Ticks
from nsklab.host.lab import files as labfiles
from nsklab.host.lab.pc import LabPC, init_workdir
from nsklab.host.lab.record import RecordError
from tests.host import seed_rpl

THESIS = traj.sine(0.8, 0.2, 0.8, 0.2)  # 2499 points a cycle
QUICK = traj.sine(0.5, 0.5, 0.5, 0.5)  # 1000 points a cycle


def lab_session(folder, mode, controller=2.0, trajectory=QUICK, f12=True):
    """The lab's procedure: test() (home, addresss.c, aaa.c, traj.tra, PD),
    F12 during the first PD cycle; at its end the firmware switches to aaa.c's
    controller and save mode for 7 cycles; then test() uploads."""
    init_workdir(folder)
    traj.write_tra(folder / "traj.tra", trajectory)
    a = trajectory.params
    labfiles.write_experiment(folder / "aaa.c", labfiles.Experiment(a["amp1"], a["freq1"], a["amp2"], a["freq2"],
                                                                    controller, mode, "aaact.c"))  # fmt: skip
    session = LabPC(folder, speed=None)
    pressed = []

    def keyboard(tick):
        fw = session.fw
        if f12 and not pressed and fw["Host_Trigger"] == 1.0 and fw["i"] == trajectory.points // 3:
            pressed.append(session.press(KEY_F12))

    session.runner.after_tick.append(keyboard)
    session.runner.run(session.test(), "test")
    assert pressed or not f12
    return session


def seed_upload(session, folder):
    """The seed's Upload_Table1() on the session's firmware memory, into `folder`."""
    folder.mkdir(exist_ok=True)
    seed_rpl.upload_table1(session.fw, str(folder), npts=session.points, nstay=0)
    return folder


def lines(path):
    return path.read_text().splitlines()


@pytest.mark.parametrize("mode", range(19))
def test_the_projects_upload_agrees_with_the_seeds_writer(tmp_path, mode):
    controller = 1.0 if mode in (8, 9, 10, 11) else 2.0  # ACS adapts f and g
    session = lab_session(tmp_path, mode, controller)
    seed = seed_upload(session, tmp_path / "seed")
    ours, theirs = lines(tmp_path / "aaact.c"), lines(seed / "aaact.c")
    assert (tmp_path / "aaaref.c").read_text() == (seed / "aaaref.c").read_text()
    if mode == 6:  # the seed has no branch for it: an empty file; the project uploads it
        assert theirs == [] and len(ours) > 0 and len(ours[0].split()) == 14
        return
    width = len(labfiles.SAVE_MODES[mode])
    assert len(theirs) == 6 * (session.points - 1)  # whatever was saved
    assert len(ours) == min(7 * session.points + 1, -(-0x7FF0 // width))  # what was saved
    common = min(len(ours), len(theirs))
    assert ours[:common] == theirs[:common]


def test_read_parameter_agrees_with_the_seed(tmp_path):
    init_workdir(tmp_path)
    text = (tmp_path / "addresss.c").read_text()
    fw = LabPC(tmp_path, speed=None).fw
    ours = [(fw.address(n), float(np.float32(v))) for n, v in
            labfiles.check_parameters(fw, labfiles.read_addresses(tmp_path / "addresss.c"))]  # fmt: skip
    theirs = seed_rpl.read_parameter(tmp_path / "addresss.c", str(tmp_path / "scratch"))
    # the seed also writes atof() of a stale token to the last declaration, which has no value (fixed here)
    assert theirs[:-1] == ours and theirs[-1] == (fw.address(fw.names()[-1]), 0.0) or theirs == ours
    # the forms: a value on the next line and "2040;" read as the seed reads them
    (tmp_path / "forms.c").write_text(text.replace("= 0x0003002C; 2040", "= 0x0003002C;\n2040;"))
    entries = {e.name: e.value for e in labfiles.read_addresses(tmp_path / "forms.c") if e.value is not None}
    seed_values = dict(seed_rpl.read_parameter(tmp_path / "forms.c", str(tmp_path / "scratch")))
    assert entries["VF_kp1"] == 2040.0 == seed_values[fw.address("VF_kp1")]


@pytest.mark.parametrize(
    ("edit", "seed_reads", "message"),
    [
        ("= 0x0003002C;2040", None, "put a space between ';'"),  # the seed drops it silently
        ("= 0x0003002C; 1,5", 1.0, "atof\\(\\) would read 1"),
        ("= 0x0003002C; 3.4028236e38", float("inf"), "out of its range"),
    ],
)
def test_parameter_forms_the_seed_misreads_are_refused(tmp_path, edit, seed_reads, message):
    init_workdir(tmp_path)
    path = tmp_path / "addresss.c"
    path.write_text(path.read_text().replace("= 0x0003002C; 2040", edit))
    seed = dict(seed_rpl.read_parameter(path, str(tmp_path)))
    kp1 = LabPC(tmp_path, speed=None).fw.address("VF_kp1")
    assert seed.get(kp1) == seed_reads  # what the lab's program did with it
    with pytest.raises(labfiles.LabFileError, match=message):
        labfiles.check_parameters(LabPC(tmp_path, speed=None).fw, labfiles.read_addresses(path))


# -- rpl replay --lab on the seed's own files --------------------------------------------------


def lab_folder(tmp_path, mode, trajectory=THESIS):
    """A folder as the lab left it: the seed's aaact.c and aaaref.c, aaa.c, addresss.c; no sidecar."""
    session = lab_session(tmp_path / "run", mode, 2.0, trajectory)
    lab = seed_upload(session, tmp_path / "lab")
    for name in ("aaa.c", "addresss.c"):
        shutil.copy(tmp_path / "run" / name, lab / name)
    return lab, session


@pytest.mark.slow
@pytest.mark.parametrize("mode", [0, 5])
def test_replay_lab_passes_on_the_seeds_logs_of_the_lab_procedure(tmp_path, mode, capsys):
    lab, _ = lab_folder(tmp_path, mode)
    result = check_lab(lab / "aaact.c")
    assert result.ok and result.replayed and result.first_row == THESIS.points - 1  # F12: the cycle's last row
    assert result.mode == mode and any("from aaa.c" in n for n in result.notes)
    if mode == 0:  # 2340 records fill the buffer; the seed writes 14988
        assert result.records == 14988 and result.compared == 2340
        assert any("not from the DSP's buffer" in n for n in result.notes)
    assert main(["replay", "--lab", str(lab / "aaact.c")]) == 0
    out = capsys.readouterr().out
    assert "err1" in out and "DIFFERS" not in out


def test_replay_lab_on_mode_5_of_a_quicker_sine(tmp_path):
    lab, session = lab_folder(tmp_path, 5, QUICK)
    result = check_lab(lab / "aaact.c")
    assert result.ok and result.first_row == QUICK.points - 1 and result.compared == 6 * (QUICK.points - 1)


def test_an_edited_digit_is_named_by_record_and_time(tmp_path, capsys):
    lab, _ = lab_folder(tmp_path, 5, QUICK)
    text = (lab / "aaact.c").read_text().splitlines(keepends=True)
    fields = text[700].split()
    fields[1] = f"{float(fields[1]) + 3e-5:g}"
    text[700] = " ".join(fields) + "\n"
    (lab / "aaact.c").write_text("".join(text))
    result = check_lab(lab / "aaact.c")
    assert not result.ok and result.first_differing == {"err1": 700}
    assert main(["replay", "--lab", str(lab / "aaact.c")]) == 1
    assert "first at record 700 (t = 1.4 s)" in capsys.readouterr().out


def test_crlf_logs_are_read(tmp_path):
    lab, _ = lab_folder(tmp_path, 5, QUICK)
    for name in ("aaact.c", "aaaref.c", "aaa.c", "addresss.c"):
        path = lab / name
        path.write_bytes(path.read_bytes().replace(b"\n", b"\r\n"))
    assert check_lab(lab / "aaact.c").ok


def test_mode_6_as_the_project_writes_it_replays(tmp_path):
    session = lab_session(tmp_path, 6, 2.0, QUICK)
    for name in ("aaact.c.json", "aaact.c.rec.npz"):
        (tmp_path / name).unlink()
    result = check_lab(tmp_path / "aaact.c")
    assert result.ok and result.mode == 6 and result.first_row == QUICK.points - 1
    assert result.columns["dq1"].judged and result.columns["dq1"].differing == 0 and session
    assert result.columns["VF_p1"].judged and result.columns["u1"].judged and "proven" in result.controller_line


def test_the_seeds_empty_mode_6_file_is_one_line(tmp_path, capsys):
    lab, _ = lab_folder(tmp_path, 6, QUICK)
    assert (lab / "aaact.c").read_text() == ""
    assert main(["replay", "--lab", str(lab / "aaact.c")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no branch for save mode 6" in err


def test_a_mode_1_log_is_never_compared_as_errors(tmp_path, capsys):
    lab, _ = lab_folder(tmp_path, 1, QUICK)
    result = check_lab(lab / "aaact.c")
    assert result.mode == 1 and not result.replayed and "err1" not in result.columns
    (lab / "aaa.c").unlink()  # without aaa.c two values a record fit many save modes
    with pytest.raises(RecordError, match="fit save modes 1, 3, 5, 8"):
        check_lab(lab / "aaact.c")


# -- the host's keys and procedures as Rpl.c has them ---------------------------------------------


@pytest.mark.parametrize(("code", "flag", "hold"), [(KEY_STAY, 98.0, "here"), (KEY_ZERO, 97.0, "zero")])
def test_stay_and_zero_keep_zero_torque_as_the_seed(tmp_path, code, flag, hold):
    init_workdir(tmp_path)
    session = LabPC(tmp_path, speed=None)

    def program():
        yield from session.read_traj_from_file()
        session.ex.put("VI_PTS", session.points)
        session.ex.slave_trigger(1.0)
        yield Ticks(10_000)  # ended by the key

    def keyboard(tick):
        if tick == 400:
            session.press(code)

    session.runner.after_tick.append(keyboard)
    session.runner.run(program(), "run")
    for _ in range(200):
        session.runner.step()
    fw = session.fw
    assert fw["VF_controlflag"] == flag and fw["Host_Trigger"] == 0.0 and (fw["u1"], fw["u2"]) == (0, 0)
    expected = (fw["pos1"], fw["pos2"]) if hold == "here" else (0, 0)
    assert (fw["ref1"], fw["ref2"]) == (float(expected[0]), float(expected[1]))


def test_test_without_f12_writes_an_empty_aaact_and_the_whole_table(tmp_path):
    session = lab_session(tmp_path, 5, 2.0, QUICK, f12=False)
    assert (tmp_path / "aaact.c").read_text() == ""
    assert len(lines(tmp_path / "aaaref.c")) == QUICK.points
    assert any("nothing was saved (no F12)" in m for m in session.runner.messages)


def test_a_log_whose_aaa_c_names_another_save_mode_is_read_by_its_columns(tmp_path, capsys):
    """`rpl run --save 0` in a folder whose aaa.c says save 5 (rpl init's): the
    log's 15 columns are save mode 0's alone, so it is read as mode 0 and the
    note says why; a column count that fits several modes is still refused."""
    assert main(["run", "--workdir", str(tmp_path), "--controller", "PD", "--freq", "0.5", "--amp", "0.5",
                 "--cycles", "1", "--save", "0"]) == 0  # fmt: skip
    capsys.readouterr()
    for name in ("aaact.c.json", "aaact.c.rec.npz"):
        (tmp_path / name).unlink()
    assert labfiles.read_experiment(tmp_path / "aaa.c").save == 5
    result = check_lab(tmp_path / "aaact.c", controller="PD")
    assert result.ok and result.mode == 0
    assert any("aaa.c says save 5" in n for n in result.notes)
    labfiles.write_experiment(tmp_path / "aaa.c", labfiles.Experiment(0.5, 0.5, 0.5, 0.5, 2, 1, "aaact.c"))
    (tmp_path / "aaact.c").write_text("0 0 0\n0.002 1e-05 2e-05\n")  # 2 values: modes 1, 3, 5, 8-18 and aaa.c's 1
    assert check_lab(tmp_path / "aaact.c").mode == 1
