"""rpl plot and rpl report."""

import hashlib
import json

import pytest

from nsklab import traj
from nsklab.host.analysis.report import make_report
from nsklab.host.cli import main
from nsklab.host.core.spec import ExperimentSpec
from nsklab.host.lab.pc import run_in_workdir
from nsklab.host.lab.record import RecordError

FAST = traj.sine(0.3, 1.0, 0.3, 1.0)


@pytest.mark.parametrize("save, figures", [(0, {"tracking", "q1", "q2", "z"}), (6, {"tracking", "p", "fv", "fc"}),
                                           (7, {"p"}), (1, {"velocity"}), (18, {"z"})])  # fmt: skip
def test_plot_writes_the_figures_the_save_mode_allows(tmp_path, save, figures):
    run_in_workdir(
        tmp_path, ExperimentSpec(controller="ACD" if save != 6 else "ACS", amp=0.3, freq=1.0, cycles=1, save_mode=save)
    )
    assert main(["plot", str(tmp_path / "aaact.c"), "--out", str(tmp_path / "fig")]) == 0
    made = {p.name.split(".")[2] for p in (tmp_path / "fig").iterdir()}
    assert made == figures
    assert all(p.stat().st_size > 5000 for p in (tmp_path / "fig").iterdir())


def test_plot_without_sidecar_needs_a_unique_column_count(tmp_path, capsys):
    run_in_workdir(tmp_path, ExperimentSpec(controller="ACD", amp=0.3, freq=1.0, cycles=1, save_mode=5))
    (tmp_path / "aaact.c.json").unlink()
    assert main(["plot", str(tmp_path / "aaact.c")]) == 2
    assert "give --save-mode" in capsys.readouterr().err
    assert main(["plot", str(tmp_path / "aaact.c"), "--save-mode", "5"]) == 0


@pytest.mark.slow
def test_report_table_statements_and_figures(tmp_path):
    path, checks, results = make_report(tmp_path / "report", cycles=1)
    text = path.read_text()
    assert "| ACD |" in text and "## The seed's statements, on the sine" in text
    assert len(checks) == 4 and all(s.evidence for s in checks)
    assert {"ACD about half of ACS", "AC about CT", "all better than PD"} <= {s.text for s in checks}
    for name in ("errors_sin_link1.png", "norms_circle.png", "estimates_acd_sin.png", "payload_circle.png"):
        assert (tmp_path / "report" / name).stat().st_size > 5000
    pd = results[("PD", "sin", None)]
    assert pd.norm2[1] > results[("ACD", "sin", None)].norm2[1]


def test_a_bad_record_is_one_line_from_the_cli(tmp_path, capsys):
    """A record that is not a zip archive: RecordError, which the CLI turns
    into one line and exit 2 (it is a ValueError, caught with the others)."""
    from nsklab.host.lab.record import read_record

    bad = tmp_path / "aaact.c.rec.npz"
    bad.write_bytes(b"not a zip archive")
    with pytest.raises(RecordError, match="not a readable record"):
        read_record(bad)
    run_in_workdir(tmp_path, ExperimentSpec(controller="PD", amp=0.3, freq=1.0, cycles=1, save_mode=5))
    (tmp_path / "aaact.c.rec.npz").write_bytes(b"not a zip archive")
    info = json.loads((tmp_path / "aaact.c.json").read_text())
    info["record_sha256"] = hashlib.sha256(b"not a zip archive").hexdigest()
    (tmp_path / "aaact.c.json").write_text(json.dumps(info))
    assert main(["replay", str(tmp_path / "aaact.c")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rpl: ") and err.count("\n") == 1 and "not a readable record" in err
