"""Dependable at the edges, probe 3's lesser findings in the sweep (L3-L7).

A spec's value of the wrong TOML type (a list, a table, a date, a time, a
boolean, a string where a number belongs) is refused in the project's words,
naming the spec, the table and the key; an axis that gives no points is
refused like an empty list; a chunk file's place taken by a folder is refused
before anything runs; an --out inside another sweep's folder is refused.
"""

import datetime as dt
import os
import shutil
import tomllib

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from nsklab.host.batch.sweep import SweepError, points_of
from nsklab.host.core.parameters import PARAMETERS
from tests.host.cli_helpers import one_line, rpl

ONE_POINT = '[base]\ncycles = 1\n[grid]\ncontroller = ["PD"]\n'
PYTHON_WORDS = ("datetime.", "float()", "Error", "'list'", "'dict'", "Traceback", "{'", "True", "False")


def refused(tmp_path, spec: str, *extra) -> str:
    (tmp_path / "s.toml").write_text(spec)
    code, out, err = rpl("sweep", "s.toml", "--out", "o", "--workers", "1", *extra, cwd=tmp_path)
    assert code == 2, (out, err)
    assert not (tmp_path / "o").exists()  # nothing written
    return one_line(err)


# L3: a list where a law's name belongs
def test_a_list_for_the_controller_is_named_in_the_projects_words(tmp_path):
    line = refused(tmp_path, '[base]\ncontroller = ["PD"]\n')
    assert line.startswith("rpl: s.toml: [base] controller: takes a law's name or flag (PD, ")
    assert line.endswith("), got a list")


# L5: a date where a number belongs
def test_a_date_for_the_payload_is_named_in_the_projects_words(tmp_path):
    line = refused(tmp_path, "[base]\npayload = 1979-05-27\n")
    assert line == "rpl: s.toml: [base] payload: takes a number, got a date (1979-05-27)"


# L4: an axis that gives no points
@pytest.mark.parametrize("axis", ["Fc1 = {scale = []}", '"Fc1 Fs1" = {scale = []}', "controller = []"])
def test_an_axis_of_no_points_is_refused_before_anything_is_written(tmp_path, axis):
    line = refused(tmp_path, f"[base]\ncycles = 1\n[grid]\n{axis}\n")
    assert "s.toml: [grid]" in line and "an empty list" in line and "[grid]: [grid]" not in line


# The class: every value of a wrong TOML type, in every table, names its key.
NUMBERS = ("float", "int", "f", "i", "u")
SCALARS = st.one_of(
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=False, allow_infinity=False, width=32),
    st.text(alphabet='abcxyz019 .\n"\\', max_size=8),  # no word of PYTHON_WORDS by chance
    st.dates(),
    st.datetimes(),
    st.times(),
)
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=3), st.dictionaries(st.text(max_size=4), SCALARS, max_size=2))


def wrong_type(kind: str, value, in_list: bool) -> bool:
    """Whether TOML value `value` is of a type a parameter of `kind` never
    takes (the test's own table: a number kind takes int and float, a word
    kind a string, the controller either, faults a string or, in [base], a
    list of strings)."""
    if isinstance(value, bool) or isinstance(value, (dt.date, dt.time, dict)):
        return True
    if isinstance(value, list):
        return in_list or kind != "faults" or not all(isinstance(v, str) for v in value)
    if kind in NUMBERS:
        return isinstance(value, str)
    if kind in ("traj", "choice", "faults"):
        return not isinstance(value, str)
    return False  # controller: a name or a number


def kind_words(value) -> str:
    """The start of the project's words for what a value is."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, dt.datetime):
        return "a date and time ("
    if isinstance(value, dt.date):
        return "a date ("
    if isinstance(value, dt.time):
        return "a time ("
    if isinstance(value, list):
        return "a list" if value else "an empty list"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, str):
        return "a string"
    return "a number"


def assert_project_words(text: str, head: str, value) -> None:
    assert text.startswith(head + ": takes "), text
    assert f", got {kind_words(value)}" in text, text
    assert "\n" not in text and not any(w in text for w in PYTHON_WORDS), text


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(PARAMETERS)), value=VALUES, table=st.sampled_from(["base", "base.set", "grid"]))
def test_a_value_of_a_wrong_type_names_table_and_key(name, value, table):
    kind = PARAMETERS[name].kind
    assume(wrong_type(kind, value, in_list=table == "grid"))
    if table == "base":
        spec = {"base": {name: value}}
    elif table == "base.set":
        spec = {"base": {"set": {name: value}}}
    else:
        spec = {"grid": {name: [value]}}
    with pytest.raises(SweepError) as caught:
        points_of(spec, "s.toml")
    assert_project_words(str(caught.value), f"s.toml: [{table}] {name}", value)


@settings(max_examples=100, deadline=None)
@given(value=VALUES, name=st.sampled_from(["friction", "controller", "plant.p1", "cycles"]))
def test_a_choice_of_a_wrong_type_names_its_key(value, name):
    assume(wrong_type(PARAMETERS[name].kind, value, in_list=True))
    with pytest.raises(SweepError) as caught:
        points_of({"random": {"n": 2, name: {"choice": [value]}}}, "s.toml")
    assert_project_words(str(caught.value), f"s.toml: [random] {name}", value)


@settings(max_examples=100, deadline=None)
@given(value=VALUES, key=st.sampled_from(["friction_params", "plant_friction", "stages", "set"]))
def test_a_base_extra_of_a_wrong_type_names_its_key(value, key):
    right = {"friction_params": str, "plant_friction": str, "stages": list, "set": dict}[key]
    assume(not isinstance(value, right) or (key == "stages" and not all(isinstance(v, str) for v in value)))
    with pytest.raises(SweepError) as caught:
        points_of({"base": {key: value}}, "s.toml")
    text = str(caught.value)
    assert text.startswith(f"s.toml: [base] {key}: takes "), text
    assert "\n" not in text and not any(w in text for w in PYTHON_WORDS), text


@pytest.mark.parametrize(
    ("spec", "head", "got"),
    [
        ({"grid": {"Fc1": {"scale": ["2"]}}}, "s.toml: [grid] Fc1: scale takes numbers", 'got a string ("2")'),
        ({"grid": {"Fc1": {"scale": [True]}}}, "s.toml: [grid] Fc1: scale takes numbers", "got a boolean (true)"),
        (
            {"grid": {"Fc1 Fs1": {"scale": [dt.time(7, 32)]}}},
            's.toml: [grid] "Fc1 Fs1": scale takes numbers',
            "got a time (07:32:00)",
        ),  # fmt: skip
        (
            {"random": {"n": 2, "Fc1": {"uniform": [True, 2]}}},
            "s.toml: [random] Fc1: uniform takes two numbers",
            "got a boolean (true)",
        ),  # fmt: skip
        (
            {"random": {"n": 2, "Fc1": {"loguniform": ["a", 2]}}},
            "s.toml: [random] Fc1: loguniform takes two numbers",
            'got a string ("a")',
        ),  # fmt: skip
        (
            {"random": {"n": 2, "seed": dt.date(1979, 5, 27), "Fc1": {"uniform": [1, 2]}}},
            "s.toml: [random] seed: takes a whole number >= 0",
            "got a date (1979-05-27)",
        ),  # fmt: skip
        (
            {"random": {"n": [3], "Fc1": {"uniform": [1, 2]}}},
            "s.toml: [random] n: takes a whole number of draws >= 1",
            "got a list",
        ),  # fmt: skip
        ({"base": [1]}, "s.toml: [base]: takes a table", "got a list"),
        (
            {"grid": dt.datetime(1979, 5, 27, 7, 32)},
            "s.toml: [grid]: takes a table",
            "got a date and time (1979-05-27T07:32:00)",
        ),  # fmt: skip
    ],
)
def test_other_values_of_a_wrong_type_name_their_key(spec, head, got):
    with pytest.raises(SweepError) as caught:
        points_of(spec, "s.toml")
    text = str(caught.value)
    assert text.startswith(head) and text.endswith(got), text
    assert not any(w in text for w in PYTHON_WORDS), text


def test_right_types_still_run_as_before():
    base, axes, points = points_of(
        {"base": {"controller": 1, "faults": [], "set": {"Fc1": 2}},
         "grid": {"Fc1": {"scale": [0.5, 2]}, "friction": ["dahl"]},
         "random": {"n": 2, "seed": 3, "plant.p1": {"uniform": [3, 4]}}},
        "s.toml",
    )  # fmt: skip
    assert base.controller == 1 and axes == ["Fc1", "friction", "plant.p1"] and len(points) == 4


# L6: a folder in a chunk file's place
@pytest.fixture(scope="module")
def one_sweep(tmp_path_factory):
    """A folder holding r.toml and ro/, the sweep of it (run once for the module)."""
    folder = tmp_path_factory.mktemp("one_sweep")
    (folder / "r.toml").write_text(ONE_POINT)
    code, out, err = rpl("sweep", "r.toml", "--out", "ro", "--workers", "1", cwd=folder)
    assert code == 0, err
    return folder


@pytest.fixture
def swept(tmp_path, one_sweep):
    """A copy of one_sweep's folder, for a test to change."""
    shutil.copytree(one_sweep, tmp_path, dirs_exist_ok=True)
    return tmp_path


@pytest.mark.parametrize("resume", [True, False])
def test_a_folder_in_a_chunks_place_is_refused_before_any_work(swept, resume):
    chunk = swept / "ro" / "chunks" / "00000.json"
    chunk.unlink()
    chunk.mkdir()
    csv = (swept / "ro" / "results.csv").read_bytes()
    code, out, err = rpl("sweep", "r.toml", "--out", "ro", "--workers", "1", *(["--resume"] if resume else []),
                         cwd=swept)  # fmt: skip
    assert code == 2
    line = one_line(err)
    assert line.startswith("rpl: ro/chunks/00000.json: is a folder") and "recomputes" not in err
    assert chunk.is_dir() and (swept / "ro" / "results.csv").read_bytes() == csv


def test_a_fifo_in_a_chunks_place_is_refused_before_any_work(swept):
    chunk = swept / "ro" / "chunks" / "00000.json"
    chunk.unlink()
    os.mkfifo(chunk)
    code, out, err = rpl("sweep", "r.toml", "--out", "ro", "--workers", "1", "--resume", cwd=swept, timeout=60)
    assert code == 2 and one_line(err).startswith("rpl: ro/chunks/00000.json: is a FIFO")


# L7: an --out inside another sweep's folder
@pytest.mark.parametrize("inside", ["ro/chunks", "ro/records/row-00000", "ro/more"])
def test_an_out_inside_another_sweeps_folder_is_refused(swept, inside):
    before = sorted(p.name for p in (swept / "ro" / "chunks").iterdir())
    code, out, err = rpl("sweep", "r.toml", "--out", inside, "--workers", "1", cwd=swept)
    assert code == 2
    line = one_line(err)
    assert line.startswith(f"rpl: {inside}: inside ro, another sweep's folder") and "outside it" in line
    assert sorted(p.name for p in (swept / "ro" / "chunks").iterdir()) == before
    assert not (swept / inside / "results.csv").exists()


def test_a_killed_sweeps_chunks_mark_its_folder_too(tmp_path):
    (tmp_path / "cut" / "chunks").mkdir(parents=True)
    (tmp_path / "cut" / "chunks" / "00000.json").write_text("{}\n")  # sweep.json not yet written
    line = refused(tmp_path, ONE_POINT.replace('"PD"', '"ACD"'), "--out", "cut/inner")
    assert line.startswith("rpl: cut/inner: inside cut, another sweep's folder")
    assert not (tmp_path / "cut" / "inner").exists()


def test_a_uniform_draw_wider_than_a_float_is_refused_not_an_internal_error(tmp_path):
    spec = "[base]\ncycles = 1\n[random]\nn = 2\nFc1 = {uniform = [-1.7e308, 1.7e308]}\n"
    line = refused(tmp_path, spec)
    assert line.startswith("rpl: s.toml: [random] Fc1: uniform needs finite a <= b") and "b - a" in line


# [random] n with nothing to draw: said, not run as one point (the helper's note)
@pytest.mark.parametrize("table", ["[random]\nn = 5\n", "[random]\nn = 5\nseed = 3\n"])
def test_random_n_with_nothing_to_draw_is_refused(table):
    with pytest.raises(SweepError, match=r"\[random\] n = 5 but no parameter to draw"):
        points_of(tomllib.loads("[base]\ncycles = 1\n" + table))


# probe 4, M10: a point whose plant is no arm is named, before anything runs
@pytest.mark.parametrize("spec, said", [
    ('[grid]\n"plant.p1" = [0, 3.4]\n', "the point plant.p1 = 0 is no arm: plant.p1 must be a positive finite number"),
    ('"plant.p1" = 0.5\n', "the point [base] is no arm: plant.p1=0.5, plant.p2=0.4, plant.p3=0.3: M(q) is not "
                           "positive definite"),
])  # fmt: skip
def test_a_point_that_is_no_arm_is_named(tmp_path, spec, said):
    base, _, rest = spec.partition("[grid]")
    text = "[base]\ncycles = 1\n" + (base if not rest else "") + ("[grid]" + rest if rest else "")
    assert said in refused(tmp_path, text)


# probe 5, N8: an --out that holds another sweep's folder is refused, as one inside it is
def test_an_out_that_holds_another_sweeps_folder_is_refused(tmp_path):
    (tmp_path / "a" / "b").mkdir(parents=True)
    (tmp_path / "a" / "b" / "sweep.json").write_text("{}")
    (tmp_path / "s.toml").write_text(ONE_POINT)
    code, out, err = rpl("sweep", "s.toml", "--out", "a", "--workers", "1", cwd=tmp_path)
    assert code == 2, (out, err)
    assert "a: holds a/b, another sweep's folder (sweep.json)" in one_line(err)
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["b"]


# probe 7, D5: a sweep replaces only its own files in --out
@pytest.mark.parametrize("name, said", [
    ("sweep.json", "sweep.json: is no sweep's summary"),
    ("results.csv", "results.csv: is no sweep's (no sweep.json or chunk files beside it)"),
    ("chunks/x.c.json", "chunks/x.c.json: is no chunk file"),
    ("chunks/00000.json.json", "chunks/00000.json.json: is no chunk file"),
])  # fmt: skip
def test_a_sweep_never_replaces_another_writers_file_in_its_out(tmp_path, name, said):
    target = tmp_path / "o" / name
    target.parent.mkdir(parents=True)
    target.write_text("0 0 1.00531 1.00531 -0 -0 \n")
    (tmp_path / "s.toml").write_text(ONE_POINT)
    code, out, err = rpl("sweep", "s.toml", "--out", "o", "--workers", "1", cwd=tmp_path)
    assert code == 2, (out, err)
    assert said in one_line(err)
    assert target.read_text() == "0 0 1.00531 1.00531 -0 -0 \n"


def test_rpl_traj_refuses_a_sweeps_file_name(tmp_path):
    code, out, err = rpl("traj", "circle", "-o", "sweep.json", cwd=tmp_path)
    assert code == 2 and "sweep.json: is the name of a sweep's file" in one_line(err)
    assert not (tmp_path / "sweep.json").exists()
