"""Dependable at the edges: where a file named on the command line is read.

The rule (README, "Reliability", "Paths"): an input a command takes for
its experiment -- `--traj`, `--friction-params`, `--plant-friction`,
`--faults`, `--true`, a sweep spec's files -- is read only inside the
working folder (--workdir, default .), a relative name being the working
folder's; an absolute path, a '..' or a symlink that leads out of it is
refused with one line that says how to proceed, and nothing is written.
The subject of a command that examines a file (`rpl replay LOG`, `rpl diff
A B`, `rpl plot LOG`, `identify oneshot --from-log LOG`, `rpl sweep SPEC`)
may be anywhere; the files that go with it are read beside it only.  The
CLI through a subprocess.
"""

import json
import os

import pytest

from nsklab.host.cli import main  # noqa: F401  (imported at collection, as the other edge tests)
from nsklab.host.lab.pc import init_workdir
from tests.host.cli_helpers import copy_set, one_line, rpl

EXIT_REFUSED = 2
SHORT = ["--cycles", "1", "--freq", "1", "--amp", "0.3"]
SHORT_FILE = ["--cycles", "1", "--points", "10"]  # with --traj FILE (of 10 rows): --amp and --freq shape the sine only


def short(option: str) -> list[str]:
    return SHORT_FILE if option == "--traj" else SHORT


ROW = "0 0 1.00531 1.00531 -0 -0 \n"
LUGRE = json.dumps({"link1": {"fc": 2.0}})
PLAN = '[[fault]]\ntarget = "dac2"\nkind = "bias"\nvalue = 50\n'


def files_in(folder) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def layout(tmp_path):
    """work/ (a working folder), outside/ beside it holding one file of each
    kind, and work/link-* symlinks to them."""
    work, outside = tmp_path / "work", tmp_path / "outside"
    init_workdir(work)
    outside.mkdir()
    contents = {"t.tra": ROW * 10, "p.json": LUGRE, "plan.toml": PLAN}
    for name, text in contents.items():
        (outside / name).write_text(text)
        (work / f"link-{name}").symlink_to(outside / name)
    return work, outside


OPTIONS = [("--traj", "t.tra"), ("--friction-params", "p.json"), ("--plant-friction", "p.json"),
           ("--faults", "plan.toml")]  # fmt: skip


@pytest.mark.parametrize(("option", "name"), OPTIONS)
@pytest.mark.parametrize("how", ["absolute", "dotdot", "symlink"])
def test_an_input_named_on_the_command_line_is_read_only_inside_the_working_folder(layout, option, name, how):
    work, outside = layout
    given = {"absolute": str(outside / name), "dotdot": f"../outside/{name}", "symlink": f"link-{name}"}[how]
    before = files_in(work)
    code, out, err = rpl("run", "--workdir", str(work), option, given, *short(option), cwd=work, timeout=60)
    assert code == EXIT_REFUSED, (out, err)
    line = one_line(err)
    assert f"{option} {given}: leads outside the working folder {work}" in line
    assert "copy the file into it, or give --workdir the folder that holds it" in line
    assert files_in(work) == before  # nothing written


@pytest.mark.parametrize(("option", "name"), OPTIONS)
def test_the_same_input_inside_the_working_folder_is_read_absolute_or_relative(layout, option, name):
    work, outside = layout
    (work / name).write_bytes((outside / name).read_bytes())
    for given in (name, str(work / name)):
        code, out, err = rpl("run", "--workdir", str(work), option, given, *short(option), "--dry-run", cwd=outside)
        assert code == 0, (given, out, err)
    code, out, err = rpl("run", "--workdir", str(outside), option, str(outside / name), *short(option), "--dry-run",
                         cwd=work)  # fmt: skip
    assert code == 0, (out, err)  # --workdir the folder that holds it: the way the message gives


def test_a_special_file_inside_the_working_folder_is_refused_by_name(tmp_path):
    os.mkfifo(tmp_path / "p.json")
    for option in ("--friction-params", "--plant-friction", "--faults", "--traj"):
        code, out, err = rpl("run", "--workdir", str(tmp_path), option, "p.json", *short(option), cwd=tmp_path,
                             timeout=60)  # fmt: skip
        assert code == EXIT_REFUSED, (option, out, err)
        assert "p.json" in one_line(err) and "FIFO" in err


def test_identify_reads_true_in_its_working_folder(layout):
    work, outside = layout
    code, out, err = rpl("identify", "thesis", "--true", str(outside / "p.json"), cwd=work, timeout=60)
    assert code == EXIT_REFUSED, (out, err)
    assert "--true" in one_line(err) and "leads outside the working folder ." in err
    code, out, err = rpl("identify", "thesis", "--true", "../outside/p.json", "--workdir", str(work), cwd=work)
    assert code == EXIT_REFUSED and "leads outside" in one_line(err)
    assert not list(work.glob("identified*"))


@pytest.mark.parametrize(
    "base",
    ['friction_params = "link-p.json"', 'plant_friction = "link-p.json"', 'traj = "link-t.tra"', "grid-abs"],
)
def test_a_sweep_spec_reads_its_files_inside_workdir_a_symlink_out_refused(layout, base):
    work, outside = layout
    if base == "grid-abs":
        text = f'[base]\ncycles = 1\n[grid]\ntraj = ["sin", "{outside / "t.tra"}"]\n'
    else:
        text = f"[base]\ncycles = 1\n{base}\n[grid]\namp = [0.1, 0.2]\n"
    (outside / "spec.toml").write_text(text)  # the spec itself, the sweep's subject, may be anywhere
    code, out, err = rpl("sweep", str(outside / "spec.toml"), "--workdir", str(work), "--out", str(work / "runs"),
                         "--workers", "1", cwd=outside)  # fmt: skip
    assert code == EXIT_REFUSED, (out, err)
    assert "leads outside" in one_line(err) or "inside --workdir" in err
    assert not (work / "runs").exists()


@pytest.fixture(scope="module")
def uploaded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("uploaded")
    code, out, err = rpl("run", "--workdir", str(folder), *SHORT, "--save", "0", cwd=folder)  # oneshot's mode
    assert code == 0, err
    return folder


def test_the_subject_of_replay_plot_and_diff_may_be_in_another_folder(uploaded, tmp_path):
    log = str(uploaded / "aaact.c")
    for args in (["replay", log], ["replay", "--lab", log], ["diff", log, log]):
        code, out, err = rpl(*args, cwd=tmp_path)
        assert code == 0, (args, out, err)
    code, out, err = rpl("plot", log, "--out", str(tmp_path / "fig"), cwd=tmp_path)
    assert code == 0, (out, err)
    assert list((tmp_path / "fig").glob("*.png"))


@pytest.mark.parametrize("companion", ["aaaref.c", "aaa.c", "addresss.c"])
def test_the_files_beside_a_log_are_never_read_through_a_symlink_out_of_its_folder(uploaded, tmp_path, companion):
    folder = copy_set(uploaded, tmp_path / "set")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    if (folder / companion).exists():
        (elsewhere / companion).write_bytes((folder / companion).read_bytes())
        (folder / companion).unlink()
    else:
        init_workdir(elsewhere)
    (folder / companion).symlink_to(elsewhere / companion)
    commands = [["replay", "--lab", "aaact.c"], ["identify", "oneshot", "--from-log", "aaact.c"]]
    if companion == "aaaref.c":
        commands.append(["plot", "aaact.c", "--out", str(tmp_path / "fig")])
    for args in commands:
        code, out, err = rpl(*args, cwd=folder)
        assert code == EXIT_REFUSED, (args, out, err)
        assert companion in one_line(err) and "leads outside" in err
