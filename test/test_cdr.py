"""robot_dynamics.cdr: JointState layouts, the decoders (a batch, one message, the live reader) and the encoders.

Inputs are serialized by rosbags (bagutil) or by rclpy, never by our own encoder, and the encoders are checked byte
for byte against rosbags' serializer and decoded back with rclpy.
"""

from __future__ import annotations

import numpy as np
import pytest
from bagutil import PANDA_JOINTS, State, big_endian, jointstate_cdr, typestore
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from robot_dynamics.cdr import CdrError
from robot_dynamics.cdr.decode import (
    MAX_BULK_LAYOUTS,
    JointStateReader,
    decode_float64_multiarray,
    decode_jointstate,
    decode_jointstates,
)
from robot_dynamics.cdr.encode import (
    float64_multiarray_template,
    float64_multiarrays,
    jointstate_template,
    jointstates,
    stamp_column,
)
from robot_dynamics.cdr.layout import Dimension, parse_layout
from robot_dynamics.ros.messages import joint_state_from_arrays

NS = 1_000_000_000


def state_msg(names, q, qd, qdd=(), stamp_ns=5 * NS, frame_id=""):
    return joint_state_from_arrays(names, q, qd, qdd, stamp_ns=stamp_ns, frame_id=frame_id)


# ---------------------------------------------------------------------------------------------- layouts
def test_a_layout_is_where_the_fields_are_and_not_the_padding():
    raw = jointstate_cdr(typestore(), State(3 * NS + 9, ["a", "bb", "c"], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [], "f"))
    layout = parse_layout(raw)
    assert layout.size == len(raw) and layout.frame_id == "f" and layout.names == ("a", "bb", "c")
    assert (layout.position.count, layout.velocity.count, layout.effort.count) == (3, 3, 0)
    assert np.frombuffer(raw, "<f8", 3, layout.velocity.offset).tolist() == [4.0, 5.0, 6.0]
    assert layout.end == len(raw)  # rosbags writes no tail
    covered = set()
    for start, stop in layout.fixed:
        covered.update(range(start, stop))
    assert not covered & set(range(4, 12))  # not the stamp
    numbers = set(range(layout.position.offset, layout.position.stop)) | set(
        range(layout.velocity.offset, layout.velocity.stop)
    )
    assert not covered & numbers and {layout.position.count_at, layout.velocity.count_at} <= covered


def test_a_corrupt_count_is_an_error_not_an_allocation():
    raw = bytearray(jointstate_cdr(typestore(), State(0, ["j1"], [1.0], [2.0])))
    raw[20:24] = (2**31).to_bytes(4, "little")  # the name count (after the stamp and the empty frame_id)
    with pytest.raises(CdrError, match="claims"):
        parse_layout(bytes(raw))


@pytest.mark.parametrize(
    "mangle, error, needle",
    [
        (lambda raw: raw[:10], CdrError, "shorter than the encapsulation header"),
        (lambda raw: raw[:-9], CdrError, "truncated"),
        (lambda raw: b"\x00\x03" + raw[2:], CdrError, r"encapsulation 0003 is not plain CDR"),
        (lambda raw: b"\x00\x11" + raw[2:], CdrError, r"encapsulation 0011 is not plain CDR"),  # XCDR2
    ],
)
def test_bytes_that_are_not_a_jointstate_say_why(mangle, error, needle):
    raw = jointstate_cdr(typestore(), State(0, ["j1", "j2"], [1.0, 2.0], [3.0, 4.0], [5.0, 6.0]))
    with pytest.raises(error, match=needle):
        parse_layout(mangle(raw))


def test_a_name_that_is_not_utf8_and_an_inner_nul_are_read_as_rclpy_reads_them():
    raw = bytes(serialize_message(state_msg(["joint1", "joint2"], [0.3, -0.7], [1.1, -0.4])))
    not_utf8 = bytearray(raw)
    not_utf8[not_utf8.find(b"joint1")] = 0xFF
    assert parse_layout(bytes(not_utf8)).names == tuple(deserialize_message(bytes(not_utf8), JointState).name)
    assert parse_layout(bytes(not_utf8)).names[0] == "\ufffdoint1"
    with_nul = bytearray(raw)
    at = with_nul.find(b"joint2")
    with_nul[at + 4] = 0  # "join\02": rclpy (C) reads "join"
    assert (
        parse_layout(bytes(with_nul)).names
        == ("joint1", "join")
        == tuple(deserialize_message(bytes(with_nul), JointState).name)
    )


# ------------------------------------------------------------------------------------------ decoding one, the reader
def test_the_reader_keeps_a_layout_but_never_trusts_it_blindly():
    names = ["a", "bb", "c"]
    msg = state_msg(names, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0], stamp_ns=3 * NS + 9)
    raw = bytearray(serialize_message(msg))
    reader = JointStateReader()
    first = reader.read(bytes(raw))
    assert first.names == tuple(names) and first.stamp_ns == 3 * NS + 9 and first.effort.tolist() == [7.0, 8.0, 9.0]
    # encapsulation 4, stamp 8, frame_id "" (length 4, NUL 1), 3 padding, name count 4, "a" (length 4, "a\0" 2):
    padding = 4 + 8 + 5 + 3 + 4 + 6  # then 2 bytes of padding before the length of "bb"
    raw[padding] ^= 0xAA  # padding is left as the buffer had it (rclpy's serializer does too): still the same layout
    assert reader.read(bytes(raw)).position.tolist() == [1.0, 2.0, 3.0]
    same_size = bytes(serialize_message(state_msg(["c", "bb", "a"], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0])))
    assert len(same_size) == len(raw) and reader.read(same_size).names == ("c", "bb", "a")
    no_effort = bytes(serialize_message(state_msg(names, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [])))
    got, ref = reader.read(no_effort), decode_jointstate(no_effort)
    assert got.names == ref.names and got.effort.size == 0
    assert got.velocity.tolist() == ref.velocity.tolist() == [4.0, 5.0, 6.0]
    with pytest.raises(CdrError, match="truncated"):
        reader.read(bytes(raw[:-9]))
    swapped = reader.read(big_endian(bytes(raw)))  # big-endian CDR: the same values, native floats
    assert swapped.names == tuple(names) and swapped.stamp_ns == 3 * NS + 9 and swapped.effort.dtype == np.float64
    assert swapped.position.tolist() == [1.0, 2.0, 3.0] and swapped.effort.tolist() == [7.0, 8.0, 9.0]
    assert reader.read(bytes(raw)).velocity.tolist() == [4.0, 5.0, 6.0]  # and back


def test_the_reader_and_decode_jointstate_read_what_rclpy_reads():
    rng = np.random.default_rng(4)
    reader = JointStateReader()
    for k, (frame_id, names) in enumerate([("", ["j1"]), ("base", ["j1", "j2"]), ("ü", PANDA_JOINTS), ("", ["j1"])]):
        n = len(names)
        msg = state_msg(names, *(rng.standard_normal(n) for _ in range(3)), stamp_ns=k * 7 * NS + 11, frame_id=frame_id)
        raw = bytes(serialize_message(msg))
        for values in (reader.read(raw), decode_jointstate(raw)):
            assert values.stamp_ns == k * 7 * NS + 11 and values.frame_id == frame_id and values.names == tuple(names)
            for field in ("position", "velocity", "effort"):
                assert getattr(values, field).tobytes() == np.asarray(getattr(msg, field)).tobytes(), field


# ---------------------------------------------------------------------------------------------- decoding a batch
def test_decoder_reads_fast_dds_bytes_with_garbage_padding_and_a_tail():
    """rclpy/Fast DDS leaves padding uninitialised and may append bytes: neither is part of a layout."""
    msgs = []
    for i in range(5):
        m = JointState()
        m.header.stamp.sec, m.header.stamp.nanosec = 10 + i, 7
        m.header.frame_id = "ab"
        m.name = ["a", "bcd"]
        m.position = [1.0 + i, 2.0]
        m.effort = [3.0, 4.0 * i]
        msgs.append(serialize_message(m))
    batch = decode_jointstates(msgs)
    assert not batch.errors and len(batch.groups) == 1
    g = batch.groups[0]
    assert g.layout.names == ("a", "bcd") and g.layout.frame_id == "ab"
    assert g.stamp_ns.tolist() == [(10 + i) * NS + 7 for i in range(5)]
    assert g.position[:, 0].tolist() == [1.0, 2.0, 3.0, 4.0, 5.0] and g.velocity.shape == (5, 0)
    assert g.effort[:, 1].tolist() == [0.0, 4.0, 8.0, 12.0, 16.0]


def test_bulk_decoding_groups_layouts_and_reports_bad_messages_without_raising():
    ts = typestore()
    a = [jointstate_cdr(ts, State(i, ["j1", "j2"], [i, 1.0], [2.0, 3.0])) for i in range(6)]
    swapped = jointstate_cdr(ts, State(100, ["j2", "j1"], [5.0, 6.0], [7.0, 8.0]))  # same size, other layout
    longer = jointstate_cdr(ts, State(200, ["j1", "j2", "j3"], [1, 2, 3], [4, 5, 6]))
    datas = [*a[:3], swapped, a[3][:-5], longer, b"\x00\x02\x00\x00" + a[4][4:], b"\x00\x01", a[5]]
    batch = decode_jointstates(datas)
    assert batch.count == 9 and set(batch.errors) == {4, 6, 7}
    assert "truncated" in batch.errors[4] and "not plain CDR" in batch.errors[6] and "truncated" in batch.errors[7]
    by_names = {g.layout.names: g for g in batch.groups}
    assert by_names[("j1", "j2")].index.tolist() == [0, 1, 2, 8]
    assert by_names[("j1", "j2")].position[:, 0].tolist() == [0.0, 1.0, 2.0, 5.0]
    assert by_names[("j2", "j1")].index.tolist() == [3] and by_names[("j1", "j2", "j3")].index.tolist() == [5]
    assert decode_jointstates([]).count == 0


def test_a_batch_of_more_layouts_than_the_bulk_path_takes_decodes_message_by_message():
    ts = typestore()
    names = [[f"j{k}", "x"] for k in range(MAX_BULK_LAYOUTS + 4)]  # one size, every message another layout
    datas = [jointstate_cdr(ts, State(k, names[k % len(names)], [k, 1.0], [2.0, k])) for k in range(40)]
    batch = decode_jointstates(datas)
    assert not batch.errors and len(batch.groups) == len(names)
    for g in batch.groups:
        for row, i in enumerate(g.index.tolist()):
            one = decode_jointstate(datas[i])
            assert g.layout.names == one.names and g.stamp_ns[row] == one.stamp_ns == i
            assert g.position[row].tolist() == one.position.tolist()
            assert g.velocity[row].tolist() == one.velocity.tolist()


# ---------------------------------------------------------------------------------------------- encoding
CASES = [
    ("", ["a", "bcd"], (2, 0, 2)),
    ("base_link", [], (0, 0, 0)),
    ("x", PANDA_JOINTS, (7, 7, 7)),
    ("ü", ["jöint"], (1, 1, 0)),
    ("abc", ["j1", "j22", "j333", "j4444"], (4, 4, 4)),
]
FIELDS = ("position", "velocity", "effort")


@pytest.mark.parametrize("frame_id,names,counts", CASES)
def test_jointstate_encoding_is_byte_for_byte_rosbags_serializer(frame_id, names, counts):
    ts = typestore()
    rng = np.random.default_rng(1)
    arrays = [rng.standard_normal((3, c)) for c in counts]
    stamps = np.array([0, 1_500_000_001, -3])
    given = {k: a if a.shape[1] else None for k, a in zip(FIELDS, arrays)}
    rows = jointstates(stamps, names, **given, frame_id=frame_id).rows()
    assert rows.shape[0] == 3
    for i in range(3):
        expected = jointstate_cdr(ts, State(int(stamps[i]), names, arrays[0][i], arrays[1][i], arrays[2][i], frame_id))
        assert rows[i].tobytes() == expected


def test_float64_multiarray_encoding_is_byte_for_byte_rosbags_serializer():
    ts = typestore()
    F = ts.types["std_msgs/msg/Float64MultiArray"]
    L = ts.types["std_msgs/msg/MultiArrayLayout"]
    D = ts.types["std_msgs/msg/MultiArrayDimension"]
    data = np.random.default_rng(2).standard_normal((4, 9))
    for dims, offset in (((), 0), ((Dimension("rows", 3, 9), Dimension("cols", 3, 3)), 5)):
        rows = float64_multiarrays(data, dims, offset).rows()
        assert rows.shape[0] == 4
        for i in range(4):
            layout = L(dim=[D(label=d.label, size=d.size, stride=d.stride) for d in dims], data_offset=offset)
            assert rows[i].tobytes() == bytes(ts.serialize_cdr(F(layout=layout, data=data[i]), F.__msgtype__))
            assert decode_float64_multiarray(rows[i].tobytes()) == (list(dims), offset, pytest.approx(data[i], abs=0))


def test_one_message_from_a_template_is_its_row_of_many():
    rng = np.random.default_rng(6)
    stamps = np.array([-1, 0, 2**31 * NS - 1, 17 * NS + 5], dtype=np.int64)
    js = jointstate_template("frame", PANDA_JOINTS, position=7, effort=7)
    values = {"position": rng.standard_normal((4, 7)), "effort": rng.standard_normal((4, 7))}
    many = js.many(stamp_column(stamps), values).rows()
    assert js.many(stamps, values).rows().tobytes() == many.tobytes()  # int64 stamps or a stamp column alike
    for i, stamp in enumerate(stamps.tolist()):
        one = js.one(stamp, {k: v[i] for k, v in values.items()})
        assert one == many[i].tobytes()
        msg = deserialize_message(one, JointState)
        assert msg.header.stamp.sec * NS + msg.header.stamp.nanosec == stamp and msg.header.frame_id == "frame"
        assert list(msg.position) == values["position"][i].tolist() and len(msg.velocity) == 0
    fa = float64_multiarray_template((Dimension("rows", 2, 4), Dimension("cols", 2, 2)), 4)
    data = rng.standard_normal((3, 4))
    assert [fa.one(0, {"data": d}) for d in data] == [r.tobytes() for r in fa.many(None, {"data": data}).rows()]


def test_the_encoders_refuse_numbers_that_do_not_fit_the_layout():
    js = jointstate_template("", ["a", "b"], effort=2)
    with pytest.raises(ValueError, match="effort has 3 values, the layout needs 2"):
        js.one(0, {"effort": np.zeros(3)})
    with pytest.raises(ValueError, match=r"effort has shape \(4, 3\), the layout needs \(4, 2\)"):
        js.many(np.zeros(4, dtype=np.int64), {"effort": np.zeros((4, 3))})
    with pytest.raises(ValueError, match="does not fit builtin_interfaces/Time"):
        stamp_column(np.array([2**31 * NS], dtype=np.int64))


def test_encoded_fills_a_reused_buffer_with_only_the_columns():
    stamps = np.arange(5, dtype=np.int64) * NS
    first = jointstates(stamps, ["a"], effort=np.ones((5, 1)))
    second = jointstates(stamps + 1, ["a"], effort=np.full((5, 1), 2.0))
    out = first.rows()
    second.fill(out, template=False)
    assert out.tobytes() == second.rows().tobytes() != first.rows().tobytes()
