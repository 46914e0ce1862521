"""ACD6 on the emulated arm: the thesis's sine, six cycles, the nominal plant
and plants whose LuGre friction is x0.5 to x2 of it, no safety stop, every
estimate inside its box; under the 7.5 kg payload where ACD runs away, ACD6
holds."""

import numpy as np
import pytest

from nsklab.firmware.reference import ACD6_BOXES
from nsklab.host.cli import main  # imported before capsys: cli's ProgressBar binds sys.stderr at import
from nsklab.host.core.experiment import run
from nsklab.host.core.spec import ExperimentSpec
from nsklab.plant.params import LUGRE_LINK1, LUGRE_LINK2

FIELDS = ("beta0", "beta1", "beta2", "fc", "fs", "ws")
ESTIMATES = dict(zip(("b0", "b1", "b2", "fc", "fs", "ws"), ("b0hat", "b1hat", "b2hat", "Fchat", "Fshat", "wshat")))


def plant(scale):
    """--set pairs of a plant whose friction parameter (link, field) is scale(link, field) x nominal."""
    return [
        (f"plant.lugre.link{n}.{f}", getattr(p, f) * scale(n, f))
        for n, p in ((1, LUGRE_LINK1), (2, LUGRE_LINK2))
        for f in FIELDS
    ]


def random_plant(seed):
    rng = np.random.default_rng(seed)
    factors = {(n, f): float(np.exp(rng.uniform(np.log(0.5), np.log(2.0)))) for n in (1, 2) for f in FIELDS}
    return plant(lambda n, f: factors[(n, f)])


PLANTS = {"nominal": plant(lambda n, f: 1.0), "x0.5": plant(lambda n, f: 0.5), "x2": plant(lambda n, f: 2.0)}
PLANTS |= {f"random{seed}": random_plant(seed) for seed in (1, 2)}


@pytest.mark.parametrize("name", list(PLANTS))
def test_acd6_six_cycles_no_safety_stop(name):
    spec = ExperimentSpec(controller="ACD6", traj="sin", cycles=6, save_mode=19).with_settings(PLANTS[name])
    result = run(spec)
    assert result.complete and result.stopped is None
    assert np.all(result.norm2 < 0.6)  # ACD's on the nominal plant: 0.21, 0.35
    fw = result.session.fw
    for link in (1, 2):
        for key, (lo, hi) in ACD6_BOXES[link - 1].items():
            assert lo <= fw[f"VF_{ESTIMATES[key]}{link}"] <= hi
        assert fw[f"VF_Fchat{link}"] > 0 and fw[f"VF_b0hat{link}"] > 0  # learnt from zero


def test_payload_where_acd_runs_away_acd6_holds():
    results = {
        c: run(ExperimentSpec(controller=c, traj="sin", cycles=6, save_mode=5, payload=7.5)) for c in ("ACD", "ACD6")
    }
    assert results["ACD6"].complete
    assert np.all(results["ACD6"].norm2 < results["ACD"].norm2 / 3)


def test_acd6_upload_replays_bit_identical_in_both_implementations(tmp_path, capsys):
    assert main(["init", str(tmp_path)]) == 0
    assert main(["run", "--workdir", str(tmp_path), "--controller", "ACD6", "--cycles", "1", "--save", "19"]) == 0
    assert "records of save mode 19" in capsys.readouterr().out
    assert main(["replay", "--impl", "both", str(tmp_path / "aaact.c")]) == 0
    out = capsys.readouterr().out
    assert out.count("bit-identical") == 2
