"""Numbers in lab files read as the seed's C reads them (atof, sscanf "%f"):
cformat.c_number against the C library's own strtod, and every lab-file
parser through it."""

import ctypes

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nsklab.host.lab import files as labfiles
from nsklab.traj import LabFileError, parse_tra
from nsklab.traj.cformat import c_number, c_prefix

libc = ctypes.CDLL(None)
libc.strtod.restype = ctypes.c_double
libc.strtod.argtypes = [ctypes.c_char_p, ctypes.POINTER(ctypes.c_char_p)]


def strtod_whole(text: str):
    """(the double, whether strtod read the whole token) in the C locale."""
    data = text.encode("utf-8")
    buffer = ctypes.create_string_buffer(data)
    end = ctypes.c_char_p()
    value = libc.strtod(buffer, ctypes.byref(end))
    used = ctypes.cast(end, ctypes.c_void_p).value - ctypes.addressof(buffer)
    return value, len(data) > 0 and used == len(data)


PIECES = st.sampled_from(["0", "1", "5", "9", "12", ".", "e", "E", "+", "-", "_", "x", "0x1", "p3", "inf", "nan",
                          "infinity", " ", "\t", "\u0663", "\uff15", "\u00b2", "1_000", "(", ")", "a"])  # fmt: skip
TOKENS = st.lists(PIECES, min_size=1, max_size=8).map("".join)


def c89_form(text: str) -> bool:
    """What the lab PC's C89 atof() reads that glibc's C99 strtod also
    reads: no blanks (tokens are split on them), no hex float, no nan(...)."""
    low = text.lower()
    return not any(c.isspace() for c in text) and "x" not in low and "(" not in low


@settings(max_examples=400, deadline=None)
@given(TOKENS)
def test_c_number_reads_a_token_exactly_when_c_reads_all_of_it(text):
    value, whole = strtod_whole(text)
    mine = c_number(text)
    if mine is None:
        assert not (whole and c89_form(text)), text
    else:
        assert whole, text
        assert mine == value or (mine != mine and value != value), (text, mine, value)


@settings(max_examples=300, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_c_number_reads_every_printed_double_as_c_does(x):
    for text in (repr(x), "%g" % x, "%.17e" % x):  # noqa: UP031 -- C's formats
        value, whole = strtod_whole(text)
        assert whole and c_number(text) == value


@pytest.mark.parametrize("text", ["1_000", "\u0663", "\uff15", " 5", "5 ", "0x10", "1,5", "", "+", ".", "e5"])
def test_what_python_reads_and_c_does_not(text):
    assert c_number(text) is None


@pytest.mark.parametrize(("text", "atof"), [("1,5", 1.0), ("12abc", 12.0), ("1_000", 1.0), ("\u0663", 0.0),
                                            ("-.5e1x", -5.0), ("abc", 0.0)])  # fmt: skip
def test_c_prefix_is_what_atof_reads(text, atof):
    assert c_prefix(text) == atof


@pytest.mark.parametrize("odd", ["1_000", "\u0663", "\uff15"])
def test_every_lab_file_parser_refuses_what_c_would_not_read(odd):
    with pytest.raises(LabFileError, match="traj.tra:2: '.*' is not a number"):
        parse_tra(f"0 0 0 0 0 0\n0 {odd} 0 0 0 0\n")
    with pytest.raises(LabFileError, match="aaa.c:1: FREQ1 = '.*' is not a number"):
        labfiles.parse_experiment(f"0.8 {odd} 0.8 0.2 2 5 aaact.c\n")
    with pytest.raises(LabFileError, match="addresss.c:1: addr_VF_kp1 = '.*' is not a number"):
        labfiles.parse_addresses(f"unsigned long addr_VF_kp1 = 0x0003002C; {odd}\n")
    with pytest.raises(LabFileError, match="aaaref.c:1: '.*' is not a number"):
        labfiles.parse_reference(f"0 0 0 0 0 0 {odd}\n")
    row = " ".join(["0"] * (len(labfiles.upload_columns(5)) - 1))
    with pytest.raises(LabFileError, match="aaact.c:1: '.*' is not a number"):
        labfiles.parse_upload(f"{row} {odd}\n", 5)
