"""rpl identify oneshot: one experiment, all six LuGre parameters of each
link from its log alone (the sidecar and the record removed), against the
emulated plant's known parameters."""

import json
import math
import shutil

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from nsklab.firmware import TS
from nsklab.host.cli import main
from nsklab.host.identify import joint, oneshot
from nsklab.host.identify.files import read_lugre
from nsklab.host.identify.plants import random_plants
from nsklab.host.lab import files as labfiles
from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2
from nsklab.plant.friction import LuGre
from tests.host.test_lab_logs import lab_session, seed_upload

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


def test_the_step_functions_series_meet_their_closed_forms():
    x = np.array([1e-9, 0.01, 0.0499, 0.0501, 0.5, 30.0])
    p1, p2 = joint._phi12(x)
    assert np.allclose(p1, -np.expm1(-x) / x, rtol=1e-14, atol=0)
    big = x > 0.04  # where the closed form of phi2 still has its digits
    assert np.allclose(p2[big], ((np.exp(-x) - 1 + x) / x**2)[big], rtol=1e-10, atol=0)
    assert p2[0] == pytest.approx(0.5 - x[0] / 6, rel=1e-15)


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


MORE_DRAWS = [pytest.param(23, marks=pytest.mark.slow), pytest.param(37, marks=pytest.mark.slow)]


@pytest.mark.parametrize("draw", [11, *MORE_DRAWS])
def test_ten_random_plants_with_quantisation_within_the_targets(tmp_path, draw):
    """Each parameter drawn within x0.5-x2 of the seed's (the thesis test's
    plants, and two more draws of ten), resolver quantisation on: Fc, Fs, ws,
    beta2 within 2 %, beta0 within 5 %, beta1 within 25 % or flagged; and
    the 95 % intervals cover the truth for most parameters (they are
    statistical only)."""
    bad, covered, total = {}, 0, 0
    for n, lugre in enumerate(random_plants(10, seed=draw)):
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
    args = ["run", "--workdir", str(tmp_path), "--cycles", "1", "--freq", "1", "--amp", "0.3", "--no-upload"]
    assert main([*args, "--friction-params", "id/identified.json"]) == 0  # an input of the working folder


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--from-log", "LOG", "--noise", "1"], "--noise belongs to the emulated experiment"),
        (["--from-log", "SHORT"], "too short for the windows"),
        (["--from-log", "LOG", "--save-mode", "5"], "oneshot reads save mode 0 or 6"),
        (["--from-log", "MISSING"], "no such file"),
        (["--from-log", "MODE5"], "save mode 5 does not log err, dq and u"),
    ],
)
def test_cli_refuses_in_one_line(tmp_path, capsys, args, message):
    assert main(["run", "--workdir", str(tmp_path), "--cycles", "1", "--freq", "1", "--amp", "0.3"]) == 0  # mode 5
    capsys.readouterr()
    log = str(tmp_path / "aaact.c")
    short = tmp_path / "short"
    experiment_log(short)
    text = (short / "aaact.c").read_text().splitlines(keepends=True)
    (short / "aaact.c").write_text("".join(text[:60]))  # 0.12 s
    paths = {"LOG": log, "MODE5": log, "MISSING": str(tmp_path / "none" / "aaact.c"), "SHORT": str(short / "aaact.c")}
    args = [paths.get(a, a) for a in args]
    assert main(["identify", "oneshot", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


@given(st.lists(st.floats(-2e-3, 2e-3), min_size=1, max_size=300), st.floats(0.2, 5.0), st.floats(1.0, 5.0),
       st.floats(0.01, 0.5), st.floats(100.0, 1e4))  # fmt: skip
@example(dq=[5e-324], fc=0.21875, ratio=1.0, ws=0.5, beta0=100.0)  # a vanishing rate: no division by it
@settings(max_examples=200, deadline=None)
def test_the_bristles_never_deflect_beyond_the_stiction_level(dq, fc, ratio, ws, beta0):
    """LuGre's bound (Canudas de Wit et al. 1995): from z = 0, |z| <= Fs / beta0
    along any path; the integral of z over a tick lies between its ends' values."""
    fs = fc * ratio
    z, integral = joint.bristles(np.array(dq), fc, fs, ws, beta0)
    assert np.all(np.abs(z) <= fs / beta0 * (1 + 1e-12))
    lo, hi = np.minimum(z[:-1], z[1:]) * TS, np.maximum(z[:-1], z[1:]) * TS
    slack = 1e-12 * TS * fs / beta0
    assert np.all(integral >= lo - slack) and np.all(integral <= hi + slack)


def test_a_lab_log_written_by_the_seeds_upload_after_f12(tmp_path):
    """The lab's procedure (test(), F12 during a PD cycle, PD saving in mode
    0 for the cycles after) and the seed's own Upload_Table1(), which writes
    records past what the DSP saved: they are left out.  The quick sine under
    Section 5.2's PD was not designed for identification: link 1 comes back
    within the oneshot targets; link 2's Stribeck curve is barely crossed
    (its weak PD jumps through it), and the tool says so: Fs and ws flagged."""
    session = lab_session(tmp_path, 0, controller=10.0)
    lab = seed_upload(session, tmp_path / "lab")
    for name in ("aaa.c", "addresss.c"):
        shutil.copy(tmp_path / name, lab / name)
    q, tau, notes = oneshot.read_log(lab / "aaact.c")
    assert any("not from the DSP's buffer" in n for n in notes) and len(q) == math.ceil(0x7FF0 / 14)
    result = joint.estimate(q, tau)
    link1, link2 = result.estimates["link1"], result.estimates["link2"]
    for name, tolerance in TARGETS.items():
        assert link1[name].value == pytest.approx(getattr(LUGRE_LINK1, name), rel=tolerance), name
    for name in ("fc", "beta2", "beta1"):
        assert link2[name].value == pytest.approx(getattr(LUGRE_LINK2, name), rel=0.05), name
    assert not link2["fs"].identifiable and not link2["ws"].identifiable
    # a 7-tick filter pushes Fs to its bound: beta0, tied to ws along the valley, is flagged with it
    tied = joint.estimate(q, tau, filter_ticks=7).estimates["link2"]
    assert not tied["beta0"].identifiable and tied["beta0"].note == "moves with ws"


def test_a_parameter_the_log_does_not_inform_is_flagged_with_an_infinite_interval():
    """Link 2 never moves in this log (its torque zero, its counts constant):
    the windows say nothing of its friction, and each of its parameters is
    flagged with an infinite interval rather than given a made-up one."""
    rng = np.random.default_rng(0)
    n = 1500
    t = np.arange(n) * TS
    q = np.column_stack([np.round(0.3 * np.sin(2 * np.pi * 0.5 * t) / 4.091e-5), np.zeros(n)]) * 4.091e-5
    tau = np.column_stack([rng.normal(0, 1, n), np.zeros(n)])
    result = joint.estimate(q, tau)
    assert all(not e.identifiable and e.ci95 == math.inf for e in result.estimates["link2"].values())


def test_computed_torque_tracks_the_experiment_as_well(tmp_path):
    log = oneshot.run_experiment(tmp_path, controller="CT")
    assert labfiles.read_experiment(tmp_path / "aaa.c").controller == 3.0
    result = joint.estimate(*oneshot.read_log(log)[:2])
    assert not within_targets(result, (LUGRE_LINK1, LUGRE_LINK2))


def test_noise_lengthens_the_filter_and_the_estimate_degrades_gracefully(tmp_path):
    result = joint.estimate(*oneshot.read_log(experiment_log(tmp_path, noise=1.0))[:2])
    assert result.filter_ticks == joint.FILTER_NOISY and 0.8 < result.noise_counts < 1.2
    wider = {k: 5 * v for k, v in TARGETS.items()}  # what the README's table states, with room
    for (link, name), e in errors(result, (LUGRE_LINK1, LUGRE_LINK2)).items():
        assert abs(e) <= wider[name], (link, name, e)


def test_from_log_with_true_compares_with_it(tmp_path, capsys):
    true = {"link2": {"fc": 1.0, "fs": 2.0, "ws": 0.07, "beta0": 600.0, "beta2": 0.5}}
    (tmp_path / "true.json").write_text(json.dumps(true))
    log = experiment_log(tmp_path / "exp", read_lugre(tmp_path / "true.json"))
    assert main(["identify", "oneshot", "--from-log", str(log), "--true", "true.json", "--workdir", str(tmp_path),
                 "--link", "2", "--rigid-body"]) == 0  # fmt: skip
    out = capsys.readouterr().out.splitlines()
    assert "true" in out[0] and "link 1" not in "".join(out)
    ws = next(line for line in out if line.split()[:3] == ["link", "2", "ws"])
    assert float(ws.split()[3]) == 0.07 and abs(float(ws.split()[-1].rstrip("%"))) < 2
    assert any(line.split()[:2] == ["arm", "p1"] for line in out)


def test_from_log_of_a_plain_rpl_run_in_save_mode_0(tmp_path, capsys):
    """`rpl run --controller PD --save 0` on the thesis's sine, in a folder
    rpl init made (its aaa.c says save 5: the log's columns decide), the
    sidecar removed: the seed's plant comes back within 2 %."""
    assert main(["run", "--workdir", str(tmp_path), "--controller", "PD", "--save", "0", "--cycles", "1"]) == 0
    for name in ("aaact.c.json", "aaact.c.rec.npz"):
        (tmp_path / name).unlink()
    capsys.readouterr()
    assert main(["identify", "oneshot", "--from-log", str(tmp_path / "aaact.c"), "--out", str(tmp_path / "id")]) == 0
    doc = json.loads((tmp_path / "id" / "identified.json").read_text())
    assert "the only save mode with 15 columns" in doc["diagnostics"]["notes"][0]
    for link, seed in (("link1", LUGRE_LINK1), ("link2", LUGRE_LINK2)):
        for name in joint.NAMES:
            assert doc[link][name]["value"] == pytest.approx(getattr(seed, name), rel=0.02), (link, name)
