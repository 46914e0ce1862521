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
