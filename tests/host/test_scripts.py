"""Session scripts: the parser, `rpl shell --script/--record/--update`, every
lab procedure in examples/sessions, and recorded sessions replayed to the byte."""

import io
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nsklab import traj
from nsklab.firmware import Firmware
from nsklab.host.cli import main
from nsklab.host.lab.pc import init_workdir
from nsklab.host.shell.headless import run_script
from nsklab.host.shell.script import (
    KEYS,
    Expect,
    ExpectFile,
    Key,
    ScriptError,
    Type,
    Wait,
    WaitIdle,
    number_text,
    parse_script,
)

SESSIONS = Path(__file__).resolve().parents[2] / "examples" / "sessions"
EXAMPLES = sorted(SESSIONS.glob("*.rpl"))
LAB_FILE = re.compile(r"^(aaact\.c|aaaref\.c|ct\.c|other\.c|traj\.tra)(\.\d+)?$")


def test_there_are_ten_lab_procedures():
    assert len(EXAMPLES) >= 10


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_lab_procedure(script, tmp_path):
    out = io.StringIO()
    status = run_script(script, tmp_path / "lab", out=out)
    assert status == 0, out.getvalue()[-2000:]
    assert "Traceback" not in out.getvalue() and "internal error" not in out.getvalue()


@pytest.mark.parametrize(
    "script, old, new",
    [
        ("f2_f12.rpl", "expect file aaact.c records 16376", "expect file aaact.c records 16375"),
        ("home_after_stay.rpl", "expect VF_controlflag == 98", "expect VF_controlflag == 97"),
    ],
)
def test_a_changed_number_fails_naming_its_line(script, old, new, tmp_path, capsys):
    text = (SESSIONS / script).read_text()
    line = text.splitlines().index(old) + 1
    broken = tmp_path / script
    broken.write_text(text.replace(old, new))
    assert main(["shell", "--script", str(broken), "--workdir", str(tmp_path / "lab")]) == 1
    out = capsys.readouterr().out
    assert f"{broken}:{line}: {new}: FAILS" in out


@pytest.mark.parametrize(
    "line, message",
    [
        ("tpye help", "unknown action 'tpye'"),
        ("key F11", "no key 'F11'"),
        ("wait 3", "wait N s, wait N ticks or wait until idle"),
        ("wait -1 s", "N must not be negative"),
        ("wait 1.5 ticks", "ticks are whole"),
        ("wait nan s", "N must be finite"),
        ("wait 1_000 s", "N must be a number, got '1_000' (C's decimal form"),
        ("wait \uff15 ticks", "N must be a number"),
        ("expect VF_kp1 == \u0663", "NUMBER must be a number"),
        ("expect VF_kp 3 == 2", "expect NAME OP NUMBER"),
        ("expect VF_kp == 3", "no firmware variable 'VF_kp'"),
        ("expect TF_q1 == 0", "is a table"),
        ("expect VF_kp1 == 1e39", "out of its range"),
        ("expect VF_kp1 =< 3", "expect NAME OP NUMBER"),
        ("expect file aaact.c records 2.5", "whole number"),
        ("type", "type needs a command line"),
    ],
)
def test_bad_script_is_refused_with_its_line(line, message, tmp_path, capsys):
    script = tmp_path / "bad.rpl"
    script.write_text(f"# a comment\nwait 1 s\n{line}\n")
    with pytest.raises(ScriptError, match=f"bad.rpl:3: .*{re.escape(message)}"):
        parse_script(script.read_text(), str(script), Firmware())
    assert main(["shell", "--script", str(script), "--workdir", str(tmp_path / "lab")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rpl: ") and "bad.rpl:3: " in err and message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "lab").exists()  # nothing ran, nothing was written


def test_unreadable_script_exit_2(tmp_path, capsys):
    assert main(["shell", "--script", str(tmp_path / "none.rpl"), "--workdir", str(tmp_path / "lab")]) == 2
    assert "none.rpl: no such file" in capsys.readouterr().err
    assert main(["shell", "--update"]) == 2


def test_update_rewrites_the_numbers(tmp_path):
    script = tmp_path / "s.rpl"
    script.write_text("wait until idle\nexpect VF_controlflag == 1   # golden\nexpect file aaact.c records 9\n"
                      "expect VI_PTS > 0\n")  # fmt: skip
    lab = tmp_path / "lab"
    init_workdir(lab)
    traj.write_tra(lab / "traj.tra", traj.sine(0.3, 1.0, 0.3, 1.0))
    shutil.copytree(lab, tmp_path / "fresh")
    assert run_script(script, lab, out=io.StringIO()) == 1
    assert run_script(script, tmp_path / "lab2", update=True, out=io.StringIO()) == 0
    assert script.read_text().splitlines()[1:3] == ["expect VF_controlflag == 10   # golden",
                                                   "expect file aaact.c records 0"]  # fmt: skip
    assert run_script(script, tmp_path / "fresh", out=io.StringIO()) == 0


# -- the parser ---------------------------------------------------------------------------
NAMES = ["VF_controlflag", "err2", "VI_PTS", "VF_kp1", "k"]
actions = st.one_of(
    st.builds(lambda c: f"type {c}", st.sampled_from(["home", "run 2", "sin 0.3 1 0.3 1", "upload x.c", "get k"])),
    st.builds(lambda k: f"key {k}", st.sampled_from(list(KEYS))),
    st.builds(lambda n: f"wait {n} ticks", st.integers(0, 10**6)),
    st.builds(lambda n: f"wait {n:g} s", st.floats(0, 1e4, allow_nan=False)),
    st.just("wait until idle"),
    st.builds(lambda n, op, x: f"expect {n} {op} {x:g}", st.sampled_from(NAMES),
              st.sampled_from(["==", "!=", "<", "<=", ">", ">="]), st.floats(-1e30, 1e30, allow_nan=False)),
    st.builds(lambda f, n: f"expect file {f} records {n}", st.sampled_from(["aaact.c", "ct.c"]), st.integers(0, 10**5)),
)  # fmt: skip


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(actions, st.sampled_from(["", "  # why", "\t"])), max_size=12), st.integers(0, 3))
def test_scripts_parse_line_by_line(lines, blanks):
    text = "\n".join(["# header", *[""] * blanks, *(a + c for a, c in lines)])
    parsed = parse_script(text, "gen.rpl", Firmware())
    assert len(parsed) == len(lines)
    kinds = {"type": Type, "key": Key, "wait": (Wait, WaitIdle), "expect": (Expect, ExpectFile)}
    for n, (action, (line, _)) in enumerate(zip(parsed, lines)):
        assert isinstance(action, kinds[line.split()[0]]) and action.text == line.strip()
        assert action.line == 2 + blanks + n
        if isinstance(action, (Expect, ExpectFile)):  # the span is the number, for --update
            raw = text.splitlines()[action.line - 1]
            assert float(raw[action.span[0] : action.span[1]]) == float(line.split()[-1])


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=60))
def test_any_text_is_parsed_or_refused_with_its_line(text):
    try:
        parse_script(text, "any.rpl", Firmware())
    except ScriptError as exc:
        assert re.match(r"any\.rpl:\d+: ", str(exc))


@given(st.floats(width=32, allow_nan=False, allow_infinity=False))
def test_number_text_reads_back_to_the_same_float32(value):
    assert np.float32(float(number_text(value, False))) == np.float32(value)


# -- recorded sessions replay to the byte ----------------------------------------------------
def lab_files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if LAB_FILE.match(p.name)}


def records_equal(a: Path, b: Path) -> None:
    """The records' arrays (the .npz zip itself carries its write time)."""
    for rec in sorted(a.glob("*.rec.npz")):
        with np.load(rec) as x, np.load(b / rec.name) as y:
            assert sorted(x.files) == sorted(y.files)
            for name in x.files:
                assert np.array_equal(x[name], y[name]), (rec.name, name)


def fast_lab(folder: Path) -> Path:
    init_workdir(folder)
    traj.write_tra(folder / "traj.tra", traj.sine(0.3, 1.0, 0.3, 1.0))  # 500 points: short sessions
    return folder


LINES = ["home", "run 1", "upload", "upload other.c", "sin 0.3 1 0.3 1", "controller ACS", "display 1", "stay",
         "test", "status", "params", "set VF_CYCNUM 2", "frobnicate", "pause", "resume", "speed 3"]  # fmt: skip
session_actions = st.lists(
    st.one_of(
        st.builds(lambda c: f"type {c}", st.sampled_from(LINES)),
        st.builds(lambda k: f"key {k}", st.sampled_from(list(KEYS))),
        st.builds(lambda n: f"wait {n} ticks", st.integers(0, 2500)),
        st.just("wait until idle"),
    ),
    min_size=1,
    max_size=7,
)


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(session_actions)
def test_a_session_recorded_and_rerun_gives_the_same_files_and_messages(tmp_path_factory, actions):
    base = tmp_path_factory.mktemp("session")
    script, recorded = base / "s.rpl", base / "recorded.rpl"
    script.write_text("\n".join(actions) + "\n")
    first, second = io.StringIO(), io.StringIO()
    status = run_script(script, fast_lab(base / "one"), record=recorded, out=first)
    if not recorded.exists():  # a script that stopped (F7's home holds test() past `wait until idle`'s bound): said
        assert status != 0 and f"--record {recorded} not written" in first.getvalue(), first.getvalue()
        return
    run_script(recorded, fast_lab(base / "two"), out=second)
    one = first.getvalue().replace(str(base / "one"), "LAB").splitlines()
    two = second.getvalue().replace(str(base / "two"), "LAB").splitlines()
    assert one[:-1] == two[:-1]
    assert one[-1].split(": ", 1)[1] == two[-1].split(": ", 1)[1]  # the summary, but for the script's name
    assert lab_files(base / "one") == lab_files(base / "two")
    records_equal(base / "one", base / "two")


def test_record_into_a_missing_folder_is_refused_before_the_session(tmp_path, capsys):
    script = tmp_path / "s.rpl"
    script.write_text("wait 1 ticks\n")
    args = [
        "shell",
        "--script",
        str(script),
        "--workdir",
        str(tmp_path / "lab"),
        "--record",
        str(tmp_path / "no/r.rpl"),
    ]
    assert main(args) == 2
    assert "--record" in capsys.readouterr().err and not (tmp_path / "lab").exists()
