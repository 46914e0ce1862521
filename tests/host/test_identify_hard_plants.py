"""`rpl identify` on legitimate but hard plants (issue 23, S21).

Plants inside the parameter table's ranges that an experiment cannot drive
or a fit cannot resolve: every way ends in one line saying what failed and
what to do, a safety stop with exit 3 (as `rpl run`'s), a fit that cannot be
made with exit 1; never a traceback, never exit 70; nothing identified is
written.  Through a subprocess, as a person runs it.
"""

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from nsklab.host.identify.failures import FitImpossible, check_finite, step
from nsklab.host.identify.thesis import Estimate

EXIT_FIT_IMPOSSIBLE, EXIT_STOPPED = 1, 3
SECTION_5_4 = {"fc": 1.857, "fs": 11, "ws": 0.1, "beta0": 300, "beta1": 5, "beta2": 2}


def plant_file(folder, name="p.json", **changes):
    values = {**SECTION_5_4, **changes}
    (folder / name).write_text(json.dumps({"link1": values, "link2": values}))
    return name


def rpl(*args, cwd):
    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "identify", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    return done.returncode, done.stderr


def one_line(err: str) -> str:
    assert "Traceback" not in err and "internal error" not in err, err
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("note:")]
    assert len(lines) == 1 and lines[0].startswith("rpl: identify "), err
    return lines[0]


def no_internal_error_file(folder):
    assert not list(folder.glob("rpl-internal-error-*")), list(folder.iterdir())


@pytest.mark.parametrize("method", [["thesis", "--link", "1"], ["oneshot"]])
def test_a_stiff_plant_that_stops_the_experiment_for_safety_is_exit_3(tmp_path, method):
    name = plant_file(tmp_path, beta0=1e7)  # in the table's range (0 to 1e7 N m/rad)
    code, err = rpl(*method, "--true", name, "--out", "o", cwd=tmp_path)
    assert code == EXIT_STOPPED, err
    line = one_line(err)
    assert "stopped for safety at tick" in line and "nothing identified" in line and "--true" in line
    assert not (tmp_path / "o" / "identified.json").exists()
    if method[0] == "oneshot":  # what was saved is kept, as rpl run keeps it, and named
        assert "o/experiment" in line and (tmp_path / "o" / "experiment" / "aaact.c").is_file()
    no_internal_error_file(tmp_path)


@pytest.mark.parametrize("changes, names", [({"ws": 1e-6}, "ws"), ({"fc": 1e6, "fs": 1e7}, "fc and beta2")])
def test_a_fit_the_experiment_cannot_make_is_one_line_naming_the_parameter_and_exit_1(tmp_path, changes, names):
    name = plant_file(tmp_path, **changes)
    code, err = rpl("thesis", "--link", "1", "--true", name, "--out", "o", cwd=tmp_path)
    assert code == EXIT_FIT_IMPOSSIBLE, err
    line = one_line(err)
    assert f"{names} cannot be fitted" in line and "check --true's values" in line
    assert not (tmp_path / "o").exists()
    no_internal_error_file(tmp_path)


def test_noise_within_its_range_that_defeats_the_fit_says_to_lower_it(tmp_path):
    code, err = rpl("thesis", "--link", "2", "--noise", "100", "--out", "n", cwd=tmp_path)
    assert code == EXIT_FIT_IMPOSSIBLE, err
    assert "lower --noise (now 100 counts)" in one_line(err)
    assert not (tmp_path / "n").exists()


@pytest.mark.slow
@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.floats(-1, 1), min_size=6, max_size=6), st.sampled_from(["thesis", "oneshot"]))
@example(exponents=[0.0, 1.0, 0.0, 0.0, 0.0, 0.0], method="thesis")  # a CI run: numpy's warnings before the line
def test_random_plants_a_decade_either_side_of_section_5_4_end_in_a_result_or_one_line(tmp_path, exponents, method):
    """The probe's class: each LuGre parameter x0.1 to x10 (fs >= 1.5 fc kept): 9 of 12 ended exit 70."""
    values = {k: v * 10**e for (k, v), e in zip(SECTION_5_4.items(), exponents)}
    values["fs"] = max(values["fs"], 1.5 * values["fc"])
    name = plant_file(tmp_path, "r.json", **values)
    args = [method, "--link", "1"] if method == "thesis" else [method]
    code, err = rpl(*args, "--true", name, cwd=tmp_path)
    assert code in (0, EXIT_FIT_IMPOSSIBLE, EXIT_STOPPED), err
    if code:
        one_line(err)
    no_internal_error_file(tmp_path)


def test_an_estimate_that_is_not_finite_is_a_fit_impossible_naming_it():
    estimates = {"fc": Estimate(1.0, 0.1), "ws": Estimate(float("nan"), 0.1), "beta0": Estimate(3.0, float("inf"))}
    with pytest.raises(FitImpossible, match=r"link 1: ws, beta0 cannot be fitted: the fit gives ws = nan"):
        check_finite("link 1", estimates)
    check_finite("link 1", {"beta0": Estimate(3.0, float("inf"))}, intervals=False)  # oneshot flags it instead


def test_a_singular_fit_inside_a_step_is_a_fit_impossible_and_a_bug_stays_a_bug():
    with pytest.raises(FitImpossible, match="ws cannot be fitted: the data give a singular least-squares problem"):
        with step("link 1, the constant-velocity runs", "ws"):
            np.linalg.inv(np.zeros((2, 2)))
    with pytest.raises(KeyError):
        with step("link 1", "ws"):
            {}["a bug"]
