"""The eighth hostile probe of issue 23 (its findings, each as the user
meets it): an output given an empty or blank name."""

import tempfile

import pytest

from nsklab.host.cli import main
from tests.host.cli_helpers import one_line

EXIT_REFUSED = 2


@pytest.fixture
def staged_in(monkeypatch):
    """The folders temporary files were staged in (every atomic write's first step)."""
    folders = []
    real = tempfile.mkstemp

    def spy(*args, **kwargs):
        folders.append(kwargs.get("dir"))
        return real(*args, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", spy)
    return folders


# S1: abspath('') is the working folder itself, so an empty name's temporary file went to the folder above it
@pytest.mark.parametrize("argv, said", [
    (["traj", "sin", "0.1", "0.5", "0.1", "0.5", "-o", ""], "rpl: '': is no file name; give the output a file's name"),
    (["traj", "circle", "-o", " "], "rpl: ' ': is no file name; give the output a file's name"),
    (["identify", "oneshot", "--out", ""], "rpl: '': is no folder name; give the results a folder"),
    (["shell", "--record", ""], "rpl: --record '': is no file name; name a new file"),
    (["shell", "--record", " "], "rpl: --record ' ': is no file name; name a new file"),
])  # fmt: skip
def test_an_empty_or_blank_output_name_is_refused_and_nothing_is_staged_above(tmp_path, monkeypatch, capsys,
                                                                               staged_in, argv, said):  # fmt: skip
    work = tmp_path / "w"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(argv) == EXIT_REFUSED
    assert one_line(capsys.readouterr().err).startswith(said)
    assert list(tmp_path.iterdir()) == [work] and list(work.iterdir()) == []
    assert staged_in == []  # not even a temporary file, anywhere


def test_the_one_writer_refuses_a_name_that_is_no_files():
    from nsklab.firmware._common import InputError, stage_file

    for name in ("", " ", "x/", ".", "..", "a/.."):
        with pytest.raises(InputError, match="is no file name"):
            stage_file(name, b"data")


# lesser ones left from earlier probes: argparse's and the table's words where the usage's belong
@pytest.mark.parametrize("argv, said", [
    (["traj", "sin", "-help"],
     "rpl: unknown option -help (options take two dashes: --help) (see 'rpl traj sin --help')"),
    (["run", "-help"], "rpl: unknown option -help (options take two dashes: --help) (see 'rpl run --help')"),
    (["traj", "sin", "1e41", "1", "1", "1"], "rpl: A1 must be a finite number within float32, got 1e+41"),
    (["traj", "sin", "1", "1", "1", "100"], "rpl: F2 must be 0.01 to 50 Hz, got 100.0"),
])  # fmt: skip
def test_a_refusal_says_the_usages_words(tmp_path, monkeypatch, capsys, argv, said):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == EXIT_REFUSED
    assert one_line(capsys.readouterr().err) == said
    assert list(tmp_path.iterdir()) == []
