"""Every parser of a file a person or the lab can hand the tool, fuzzed:
traj.tra, aaa.c, address.c/addresss.c, aaact.c, aaaref.c, the sidecar JSON,
the record npz, and the --set values.  Whatever the input, the parser gives
its result or raises the project's own error type with a one-line message;
nothing else escapes, and reading never changes a file."""

import io
import json
import os
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nsklab.firmware import Firmware
from nsklab.host.core.spec import ExperimentSpec, checked_setting
from nsklab.host.lab import files as labfiles
from nsklab.host.lab.record import RecordError, read_record, read_sidecar
from nsklab.traj import LabFileError, parse_tra

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

NUMBERISH = st.sampled_from(
    ["0", "1", "-1", "0.8", "2040", "1e39", "-1e39", "3.4028236e38", "1e-46", "nan", "inf", "-inf", "0x10", "1,5",
     "2040;", ";", "=", "0x0003002C;", "addr_VF_kp1", "unsigned", "long", "x", "", "\t", "é", "1e308", "-0"]
)  # fmt: skip
TOKENS = st.one_of(NUMBERISH, st.text(min_size=1, max_size=6))
LINES = st.lists(st.lists(TOKENS, max_size=9).map(" ".join), max_size=12)
TEXTS = st.one_of(LINES.map("\n".join), LINES.map("\r\n".join), st.text(max_size=300))


def refused_in_one_line(call, errors):
    try:
        call()
    except errors as exc:
        message = str(exc)
        assert message and "\n" not in message, repr(message)
        return True
    return False


@FUZZ
@given(TEXTS)
def test_traj_tra(text):
    def parse():
        rows = parse_tra(text, "traj.tra")
        assert rows.dtype == np.float32 and rows.shape[1] == 6 and np.all(np.isfinite(rows))

    refused_in_one_line(parse, LabFileError)


@FUZZ
@given(TEXTS)
def test_aaa_c(text):
    def parse():
        e = labfiles.parse_experiment(text, "aaa.c")
        assert all(np.isfinite(np.float32(v)) for v in (e.amp1, e.freq1, e.amp2, e.freq2, e.controller, e.save))
        assert e.saveto.lower() not in labfiles.INPUT_NAMES

    refused_in_one_line(parse, LabFileError)


ADDRESS_LINES = st.lists(
    st.tuples(st.sampled_from(["VF_kp1", "VI_PTS", "k", "u1", "VF_nope", "TF_q1", "Ts"]),
              st.sampled_from(["0x0003002C", "0x0003006C", "0x00030000", "0xFFFFFFFF", "0x12", "zz"]),
              st.sampled_from([";", "; ", ""]), NUMBERISH)
    .map(lambda t: f"unsigned long addr_{t[0]} = {t[1]}{t[2]} {t[3]}"),
    max_size=8,
)  # fmt: skip


@FUZZ
@given(st.one_of(ADDRESS_LINES.map("\n".join), TEXTS))
def test_address_files(text):
    fw = Firmware()

    def parse():
        entries = labfiles.parse_addresses(text, "addresss.c")
        for name, value in labfiles.check_parameters(fw, entries, "addresss.c"):
            fw[name] = value  # what check_parameters passes, the firmware stores: finite, in range
            assert np.isfinite(fw[name])

    refused_in_one_line(parse, LabFileError)


@FUZZ
@given(TEXTS, st.one_of(st.integers(0, 18), st.integers(-5, 100)))
def test_aaact_c(text, mode):
    def parse():
        cols = labfiles.parse_upload(text, mode, "aaact.c")
        assert list(cols) == list(labfiles.upload_columns(mode))

    refused_in_one_line(parse, LabFileError)


@FUZZ
@given(TEXTS)
def test_aaaref_c(text):
    refused_in_one_line(lambda: labfiles.parse_reference(text, "aaaref.c"), LabFileError)


JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-10, 10**6) | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=12), inner, max_size=5),
    max_leaves=12,
)
SIDECAR_KEYS = ["save_mode", "columns", "records", "record_file", "record_sha256", "upload", "reference", "sha256"]


@FUZZ
@given(st.one_of(st.dictionaries(st.sampled_from(SIDECAR_KEYS), JSON, max_size=8), JSON), st.booleans())
def test_sidecar_json(data, as_text):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "aaact.c.json"
        path.write_text(json.dumps(data) if not as_text else str(data))
        before = path.read_bytes()

        def parse():
            info = read_sidecar(path)
            assert isinstance(info["save_mode"], int) and isinstance(info["records"], int)
            assert isinstance(info["record_file"], str) and isinstance(info["record_sha256"], str)

        refused_in_one_line(parse, RecordError)
        assert path.read_bytes() == before


def _a_record() -> bytes:
    from nsklab.host.core.experiment import run
    from nsklab.host.lab.record import record_bytes

    result = run(ExperimentSpec(controller="PD", amp=0.3, freq=1.0, cycles=1, save_mode=5))
    return record_bytes(result.session.recorder.frozen(), np.zeros((3, 2), np.float32))


GOOD_RECORD = None


@FUZZ
@given(st.data())
def test_record_npz(data):
    global GOOD_RECORD
    if GOOD_RECORD is None:
        GOOD_RECORD = _a_record()
    good = GOOD_RECORD
    kind = data.draw(st.sampled_from(["flip", "truncate", "random", "arrays"]))
    if kind == "flip":
        blob = bytearray(good)
        for at in data.draw(st.lists(st.integers(0, len(good) - 1), min_size=1, max_size=4)):
            blob[at] ^= data.draw(st.integers(1, 255))
        blob = bytes(blob)
    elif kind == "truncate":
        blob = good[: data.draw(st.integers(0, len(good) - 1))]
    elif kind == "random":
        blob = data.draw(st.binary(max_size=400))
    else:  # a well-formed archive with wrong contents
        buffer = io.BytesIO()
        names = data.draw(st.lists(st.sampled_from(["positions", "action_tick", "action_name", "action_value",
                                                    "action_source", "table_tick", "table_rows", "tables",
                                                    "snapshot", "saved", "record_tick"]), unique=True))  # fmt: skip
        arrays = {}
        for name in names:
            arrays[name] = data.draw(st.sampled_from([np.zeros((2, 2), np.int32), np.array(["VF_kp1"]),
                                                      np.array([1e39]), np.zeros(3, np.uint8), np.array([-1]),
                                                      np.zeros((1, 6), np.float32)]))  # fmt: skip
        np.savez(buffer, **arrays)
        blob = buffer.getvalue()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "aaact.c.rec.npz"
        path.write_bytes(blob)
        refused_in_one_line(lambda: read_record(path), RecordError)
        assert path.read_bytes() == blob and os.listdir(folder) == ["aaact.c.rec.npz"]


@FUZZ
@given(
    st.sampled_from(
        [
            "VF_kp1",
            "VI_PTS",
            "k",
            "u1",
            "plant.p1",
            "plant.substeps",
            "plant.lugre.link2.fs",
            "plant.drive.t2c_1",
            "VF_nope",
            "plant.x",
            "cycles",
            "save_mode",
            "payload",
            "friction",
        ]
    ),
    st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-(2**40), 2**40), st.text(max_size=5)),
)
def test_settings(name, value):  # fmt: skip
    def parse():
        if name in ("cycles", "save_mode", "payload", "friction"):
            ExperimentSpec().with_settings([(name, value)])
        else:
            checked_setting(name, value)

    refused_in_one_line(parse, ValueError)
