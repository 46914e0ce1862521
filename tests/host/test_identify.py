"""rpl identify thesis: Section 5.4's method on the emulated arm, against
the plant's known parameters."""

import json

import numpy as np
import pytest

from nsklab.firmware import T2C
from nsklab.host.cli import main
from nsklab.host.identify.files import firmware_settings, read_lugre
from nsklab.host.identify.lab import derivatives, torque_at_samples
from nsklab.host.identify.plants import random_plants
from nsklab.host.identify.thesis import identify_link
from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2

TARGETS = {"fc": 0.03, "beta2": 0.03, "fs": 0.03, "ws": 0.10, "beta0": 0.10}  # the issue's, for the thesis method


def test_the_torque_at_a_sample_is_the_mean_of_the_held_values_that_meet_there():
    """A held torque sequence drives a unit inertia exactly: the centred
    filter's q_ddot at t_n matches (tau_n-1 + tau_n) / 2, not tau_n, which is
    half a tick late."""
    t = np.arange(6000) * 0.002
    tau = 25 * np.sin(2 * np.pi * 0.2 * t)  # held over (t_n, t_n+1]
    v = np.concatenate([[0.0], np.cumsum(tau[:-1] * 0.002)])  # q_dot at t_n, exactly
    q = np.concatenate([[0.0], np.cumsum(0.002 * v[:-1] + 0.5 * 0.002**2 * tau[:-1])])
    _, a = derivatives(q)
    inner = slice(100, -100)
    lag = np.max(np.abs(tau - torque_at_samples(tau))[inner])  # half a tick of the torque's slope
    assert np.max(np.abs(torque_at_samples(tau) - a)[inner]) < 0.25 * lag
    assert np.max(np.abs(tau - a)[inner]) > 0.75 * lag


def test_derivatives_of_a_known_signal():
    t = np.arange(3000) * 0.002
    v, a = derivatives(np.sin(2 * t))
    assert np.nanmax(np.abs(v - 2 * np.cos(2 * t))) < 1e-5 and np.nanmax(np.abs(a + 4 * np.sin(2 * t))) < 1e-2


@pytest.mark.parametrize("link", [1, 2])
def test_the_seeds_plant_is_identified_within_the_targets(link):
    seed = (LUGRE_LINK1, LUGRE_LINK2)[link - 1]
    result = identify_link(link)
    for name, tolerance in TARGETS.items():
        value = result.estimates[name].value
        assert abs(value - getattr(seed, name)) <= tolerance * getattr(seed, name), (name, value)
        assert result.estimates[name].ci95 >= 0
    assert result.estimates["fs"].ci95 >= 1 / T2C[link - 1]  # two break-aways that agree: not a zero interval


@pytest.mark.slow
@pytest.mark.parametrize("draw", [11])
def test_ten_random_plants_with_quantisation_within_the_targets(draw):
    """Each LuGre parameter drawn within x0.5-x2 of the seed's (Fs at least
    1.2 Fc), resolver quantisation on: the thesis method's targets, on the
    first of the three draws of ten plants oneshot is tested on.  The other
    two draws (23, 37) are measured by `make bench` ([identify], worst error
    over all thirty plants, the README's table): each draw costs about 3
    minutes of this test's time here (the per-tick path, with Python stages),
    and `make test` is kept within CI's ten minutes."""
    worst = {}
    for lugre in random_plants(10, seed=draw):
        for link in (1, 2):
            estimates = identify_link(link, lugre).estimates
            for name in TARGETS:
                true = getattr(lugre[link - 1], name)
                worst[name] = max(worst.get(name, 0.0), abs(estimates[name].value - true) / true)
    assert all(worst[name] <= TARGETS[name] for name in TARGETS), worst


def test_cli_writes_identified_json_and_closes_the_loop(tmp_path, capsys):
    true = {"link1": {"fc": 2.2, "fs": 9.0, "ws": 0.2, "beta0": 2500.0, "beta2": 1.5}, "link2": {"fc": 0.6}}
    (tmp_path / "true.json").write_text(json.dumps(true))
    assert main(["identify", "thesis", "--link", "1", "--true", str(tmp_path / "true.json"), "--out",
                 str(tmp_path / "id"), "--workdir", str(tmp_path)]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "link 1" in out and "link 2" not in out and "identified.json" in out
    identified = json.loads((tmp_path / "id" / "identified.json").read_text())
    assert abs(identified["link1"]["fc"]["value"] - 2.2) < 0.03 * 2.2
    link1, link2 = read_lugre(tmp_path / "id" / "identified.json")
    assert link2 == LUGRE_LINK2 and abs(link1.fs - 9.0) < 0.3
    settings = dict(firmware_settings((link1, link2)))
    assert settings["inv_vs1"] == pytest.approx(1 / link1.ws**2)
    args = ["run", "--workdir", str(tmp_path), "--cycles", "1", "--freq", "1", "--amp", "0.3", "--no-upload"]
    assert main([*args, "--friction-params", str(tmp_path / "id" / "identified.json"),
                 "--plant-friction", str(tmp_path / "true.json")]) == 0  # fmt: skip
    capsys.readouterr()
    (tmp_path / "bad.json").write_text('{"link1": {"fc": "x"}}')
    assert main([*args, "--plant-friction", str(tmp_path / "bad.json")]) == 2
    assert "link1.fc" in capsys.readouterr().err
