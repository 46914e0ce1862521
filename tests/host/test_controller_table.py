"""The host reads the firmware's law table: controller names, flags, the
shell's key line, `rpl run --list-controllers` and the report's matrix."""

import pytest

from nsklab.firmware import LAWS
from nsklab.host.analysis import report
from nsklab.host.cli import main
from nsklab.host.core.controllers import CONTROLLERS, FLAG_NAMES, KEYS, controller_flag
from nsklab.host.shell.commands import KEY_HELP


def test_controller_names_are_the_tables():
    assert CONTROLLERS == {law.name: law.flag for law in LAWS}
    assert KEYS == {law.key: law.name for law in LAWS}
    for law in LAWS:
        assert controller_flag(law.name) == law.flag and controller_flag(law.name.lower()) == law.flag
        assert law.flag in FLAG_NAMES


def test_unknown_controller_names_every_law():
    with pytest.raises(ValueError, match="unknown controller 'XYZ'") as info:
        controller_flag("XYZ")
    assert all(law.name in str(info.value) for law in LAWS)


def test_shell_key_line_has_every_law():
    for law in LAWS:
        assert f"{law.key} {FLAG_NAMES[law.flag]}" in KEY_HELP
    assert "F7 home" in KEY_HELP


def test_report_runs_every_law():
    assert set(report.CONTROLLERS) == set(CONTROLLERS)
    assert report.CONTROLLERS[: len(report.THESIS_CONTROLLERS)] == report.THESIS_CONTROLLERS


def test_rpl_run_list_controllers(capsys):
    assert main(["run", "--list-controllers"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:3] == ["name", "flag", "key"]
    assert [line.split()[:3] for line in lines[1:]] == [[law.name, str(law.flag), law.key] for law in LAWS]


@pytest.mark.parametrize("law", LAWS, ids=[law.name for law in LAWS])
def test_each_laws_key_selects_it_in_the_shell_session(tmp_path, law):
    from nsklab.host.core.controllers import KEY_F1
    from nsklab.host.core.runner import Ticks
    from nsklab.host.lab.pc import LabPC, init_workdir

    init_workdir(tmp_path)
    session = LabPC(tmp_path, speed=None)
    said = []

    def program():
        said.append(session.press(KEY_F1 + law.flag - 1))
        yield Ticks(1)

    session.runner.run(program(), "keys")
    assert said == [f"{law.key}: controller {FLAG_NAMES[law.flag]}"]
    assert session.fw["VF_controlflag"] == law.flag and session.fw["controlflag"] == law.flag
