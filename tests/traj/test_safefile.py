"""traj.safefile: the bounds it reads by, checked against what it bounds."""

import json

from hypothesis import given, settings
from hypothesis import strategies as st

from nsklab.traj import safefile

JSON = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=False) | st.text(alphabet='ab"\\[]{},: \n', max_size=6),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(alphabet='a"[{\\', max_size=3), inner, max_size=3)
    ),  # fmt: skip
    max_leaves=20,
)


def depth(value) -> int:
    if isinstance(value, list):
        return 1 + max((depth(v) for v in value), default=0)
    if isinstance(value, dict):
        return 1 + max((depth(v) for v in value.values()), default=0)
    return 0


@settings(max_examples=300, deadline=None)
@given(JSON, st.booleans())
def test_json_depth_is_the_nesting_of_the_value_whatever_its_strings_hold(value, indent):
    text = json.dumps(value, indent=2 if indent else None, ensure_ascii=False)
    assert safefile.json_depth(text) == depth(value)


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=300), st.integers(0, 400))
def test_read_bytes_gives_the_file_or_refuses_past_the_bound(tmp_path_factory, data, limit):
    path = tmp_path_factory.mktemp("f") / "x"
    path.write_bytes(data)
    try:
        assert safefile.read_bytes(path, limit) == data and len(data) <= limit
    except safefile.TooLarge as exc:
        assert len(data) > limit and "\n" not in str(exc)


@settings(max_examples=100, deadline=None)
@given(st.dictionaries(st.text(alphabet="ab", min_size=1, max_size=3), JSON, min_size=1, max_size=4), st.data())
def test_read_json_gives_an_object_back_and_refuses_a_key_given_twice(tmp_path_factory, value, data):
    """Fourth probe (left then): `{"a": 1, "a": 2}` in a parameter file was
    read as a = 2, the first silently dropped.  A key given twice in one
    object is now one line naming it."""
    import pytest

    from nsklab.traj import LabFileError

    path = tmp_path_factory.mktemp("j") / "x.json"
    path.write_text(json.dumps(value))
    assert safefile.read_json(path, 1 << 20, 64) == value
    key = data.draw(st.sampled_from(sorted(value)))
    path.write_text(json.dumps(value)[:-1] + f", {json.dumps(key)}: 0}}")
    with pytest.raises(LabFileError, match=f"the key {key!r} is given twice"):
        safefile.read_json(path, 1 << 20, 64)
