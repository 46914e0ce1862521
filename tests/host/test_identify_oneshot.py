"""rpl identify oneshot: one experiment, all six LuGre parameters of each
link from its log alone (the sidecar and the record removed), against the
emulated plant's known parameters."""

import json
import math

import numpy as np
import pytest

from nsklab.firmware import TS
from nsklab.host.cli import main
from nsklab.host.identify import joint, oneshot
from nsklab.host.identify.files import read_lugre
from nsklab.host.identify.plants import random_plants
from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2
from nsklab.plant.friction import LuGre

TARGETS = {"fc": 0.02, "fs": 0.02, "ws": 0.02, "beta2": 0.02, "beta0": 0.05, "beta1": 0.25}  # the issue's


def experiment_log(folder, lugre=None, noise=0.0, save_mode=0):
    """The oneshot experiment on the emulated arm, its sidecar and record
    removed: what is left is what the lab's own upload gives."""
    log = oneshot.run_experiment(folder, lugre, noise, save_mode=save_mode)
    for name in ("aaact.c.json", "aaact.c.rec.npz"):
        (folder / name).unlink()
    return log


def errors(result, lugre):
    return {(link, name): (result.estimates[f"link{link}"][name].value - getattr(lugre[link - 1], name))
            / getattr(lugre[link - 1], name) for link in (1, 2) for name in joint.NAMES}  # fmt: skip


def within_targets(result, lugre):
    """Each parameter within its target, or (beta1 only) flagged."""
    bad = {}
    for (link, name), e in errors(result, lugre).items():
        flagged = not result.estimates[f"link{link}"][name].identifiable
        if abs(e) > TARGETS[name] and not (name == "beta1" and flagged):
            bad[(link, name)] = e
    return bad


def test_bristles_follow_the_plants_friction_law():
    """The estimator's z: along a constant slide, LuGre's steady state
    sgn(v) g(v) / beta0; along a tiny displacement from rest, the displacement."""
    p = LUGRE_LINK1
    for v in (0.05, 0.14, 1.0):
        z, integral = joint.bristles(np.full(4000, v * TS), p.fc, p.fs, p.ws, p.beta0)
        g = p.fc + (p.fs - p.fc) * math.exp(-((v / p.ws) ** 2))
        assert z[-1] == pytest.approx(g / p.beta0, rel=1e-9)
        assert LuGre(p).deriv1(v, z[-1], 0.0)[0] == pytest.approx(0.0, abs=1e-9)  # the plant's z' is 0 there
        assert integral[-1] == pytest.approx(TS * z[-1], rel=1e-9)
    z, _ = joint.bristles(np.full(10, 1e-7), p.fc, p.fs, p.ws, p.beta0)
    assert z[-1] == pytest.approx(1e-6, rel=1e-3)


def test_the_design_fits_save_mode_0_and_returns_to_its_start():
    t = oneshot.design()
    assert t.points == oneshot.POINTS == math.ceil(0x7FF0 / 14)
    assert np.abs(t.q[-1]).max() < 1e-3 and np.abs(t.qd[-1]).max() < 1e-9  # back at rest where it began
    assert np.abs(t.qd).max() == pytest.approx(oneshot.FAST_VELOCITY, rel=1e-3)


def test_the_seeds_plant_from_its_log_alone(tmp_path):
    result = joint.estimate(*oneshot.read_log(experiment_log(tmp_path))[:2])
    assert not within_targets(result, (LUGRE_LINK1, LUGRE_LINK2))
    assert all(e.identifiable for link in ("link1", "link2") for e in result.estimates[link].values())
    assert all(s < 1e-3 for s in result.starts_agree.values())  # the three starts found the same optimum


def test_ten_random_plants_with_quantisation_within_the_targets(tmp_path):
    """Each parameter drawn within x0.5-x2 of the seed's (the thesis test's
    plants), resolver quantisation on: Fc, Fs, ws, beta2 within 2 %, beta0
    within 5 %, beta1 within 25 % or flagged; and the 95 % intervals cover
    the truth for most parameters (they are statistical only)."""
    bad, covered, total = {}, 0, 0
    for n, lugre in enumerate(random_plants(10)):
        result = joint.estimate(*oneshot.read_log(experiment_log(tmp_path / str(n), lugre))[:2])
        bad.update({(n, *k): v for k, v in within_targets(result, lugre).items()})
        for link in (1, 2):
            for name in joint.NAMES:
                e = result.estimates[f"link{link}"][name]
                covered += abs(e.value - getattr(lugre[link - 1], name)) <= e.ci95
                total += 1
    assert not bad, bad
    assert covered >= 0.8 * total, (covered, total)


def test_rigid_body_estimated_with_the_friction(tmp_path):
    result = joint.estimate(*oneshot.read_log(experiment_log(tmp_path))[:2], rigid_body=True)
    rigid = result.estimates["rigid"]
    for name, true in (("p1", 3.4), ("p2", 0.4), ("p3", 0.3)):
        assert rigid[name].value == pytest.approx(true, rel=0.01)
    assert not within_targets(result, (LUGRE_LINK1, LUGRE_LINK2))


def test_cli_from_log_in_save_mode_6_closes_the_loop(tmp_path, capsys):
    """A mode-6 log that rpl run wrote (no sidecar), estimated by the CLI;
    identified.json feeds rpl run --friction-params."""
    true = {"link1": {"fc": 2.5, "fs": 8.0, "ws": 0.2, "beta0": 2800.0, "beta2": 2.4}}
    (tmp_path / "true.json").write_text(json.dumps(true))
    log = experiment_log(tmp_path / "exp", read_lugre(tmp_path / "true.json"), save_mode=6)
    assert main(["identify", "oneshot", "--from-log", str(log), "--out", str(tmp_path / "id")]) == 0
    out = capsys.readouterr().out
    assert "link 2" in out and "identified.json" in out
    doc = json.loads((tmp_path / "id" / "identified.json").read_text())
    assert doc["link1"]["fc"]["value"] == pytest.approx(2.5, rel=0.02)
    assert "save mode 6" in doc["diagnostics"]["notes"][0]
    assert doc["link1"]["beta1"]["value"] == pytest.approx(math.sqrt(2800 * 4.0), rel=0.25)
    assert {p.name for p in (tmp_path / "id").iterdir()} >= {"identified.md", "oneshot_link1.png", "oneshot_link2.png"}
    link1, _ = read_lugre(tmp_path / "id" / "identified.json")
    assert link1.beta1 == doc["link1"]["beta1"]["value"]
    args = ["run", "--workdir", str(tmp_path / "run"), "--cycles", "1", "--freq", "1", "--amp", "0.3", "--no-upload"]
    assert main([*args, "--friction-params", str(tmp_path / "id" / "identified.json")]) == 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--from-log", "LOG", "--noise", "1"], "--true and --noise belong to the emulated experiment"),
        (["--from-log", "LOG", "--save-mode", "5"], "oneshot reads save mode 0 or 6"),
        (["--from-log", "MISSING"], "no such file"),
        (["--from-log", "MODE5"], "save mode 5 does not log err, dq and u"),
    ],
)
def test_cli_refuses_in_one_line(tmp_path, capsys, args, message):
    assert main(["run", "--workdir", str(tmp_path), "--cycles", "1", "--freq", "1", "--amp", "0.3"]) == 0  # mode 5
    capsys.readouterr()
    log = str(tmp_path / "aaact.c")
    args = [{"LOG": log, "MODE5": log, "MISSING": str(tmp_path / "none" / "aaact.c")}.get(a, a) for a in args]
    assert main(["identify", "oneshot", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
