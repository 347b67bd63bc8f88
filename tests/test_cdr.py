"""Vectorised CDR against rosbags' serialize_cdr, byte for byte."""

from __future__ import annotations

import copy
import dataclasses
import re
from dataclasses import replace

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from oscdata.errors import FormatError
from oscdata.io.mcap.cdr import FixedLayout
from oscdata.io.mcap.topics import TopicSpec, latent_spec, topic_table
from oscdata.io.msgtypes import msg_class, schema_text, typestore
from oscdata.layout import ARM, QUADRUPED, Field

EXTENDED_ARM = replace(ARM, robot="panda_extra", fields=(
    *ARM.fields,
    Field("flags", (2, 2), "bool", "none", dtype="bool"),
    Field("grid", (2, 3), "1", "none"),
))

SPECS: list[TopicSpec] = [*topic_table(QUADRUPED), *topic_table(ARM), *topic_table(EXTENDED_ARM),
                          latent_spec(8, 1), latent_spec(3, 0), latent_spec(2, 3)]
_TOKEN = re.compile(r"([^.\[\]]+)(?:\[(\d+)\])?")


def _members(obj: object) -> list[str]:
    return [f.name for f in dataclasses.fields(obj) if not f.name.startswith("__")]


def _set(msg: object, path: str, value: np.ndarray) -> None:
    """Set a slot value on a rosbags message, walking ``a.b[2].c`` paths (independent of FixedLayout)."""
    tokens = _TOKEN.findall(path)
    obj = msg
    for i, (name, idx) in enumerate(tokens):
        last = i == len(tokens) - 1
        if last and not idx:
            current = getattr(obj, name)
            if dataclasses.is_dataclass(current):  # Vector3, Point, Quaternion: one slot for all members
                for member, v in zip(_members(current), value.tolist(), strict=True):
                    setattr(current, member, v)
            elif isinstance(current, np.ndarray):
                setattr(obj, name, np.ascontiguousarray(value, dtype=current.dtype))
            else:
                setattr(obj, name, value.item())
            return
        obj = getattr(obj, name)
        if idx:
            if last:
                for member, v in zip(_members(obj[int(idx)]), value.tolist(), strict=True):
                    setattr(obj[int(idx)], member, v)
                return
            obj = obj[int(idx)]


def _elements(dtype: np.dtype) -> st.SearchStrategy:
    if dtype.kind == "f":
        return st.floats(allow_nan=False, width=dtype.itemsize * 8)
    if dtype.kind == "b":
        return st.booleans()
    info = np.iinfo(dtype)
    return st.integers(int(info.min), int(info.max))


def _reference(spec_layout: FixedLayout, example: object, cols: dict[str, np.ndarray], i: int) -> bytes:
    msg = copy.deepcopy(example)
    for name, values in cols.items():
        _set(msg, name, np.asarray(values[i]))
    return bytes(typestore().serialize_cdr(msg, spec_layout.typename))


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: f"{s.topic}:{s.msgtype.rsplit('/', 1)[-1]}")
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_topic_layouts_match_serialize_cdr(spec: TopicSpec, data: st.DataObject) -> None:
    layout = spec.layout
    n = data.draw(st.integers(1, 3))
    cols = {name: data.draw(hnp.arrays(s.dtype.newbyteorder("="), (n, *s.shape), elements=_elements(s.dtype)))
            for name, s in layout.slots.items()}
    ours = layout.serialize(cols, n)
    for i in range(n):
        assert bytes(ours[i]) == _reference(layout, spec.example, cols, i)
    back = layout.deserialize(ours)
    for name, values in cols.items():
        assert back[name].dtype == values.dtype
        assert back[name].tobytes() == values.tobytes()  # bitwise, so -0.0 stays -0.0


def test_special_floats_are_bit_exact() -> None:
    spec = topic_table(QUADRUPED)[0]
    special = np.array([-0.0, 0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
                        -1.7976931348623157e308, np.inf, -np.inf, 1e-300, np.nextafter(1.0, 2.0), -1.0])
    cols = {"position": special[None], "velocity": special[::-1][None], "effort": -special[None]}
    ours = spec.layout.serialize(cols, 1)
    assert bytes(ours[0]) == _reference(spec.layout, spec.example, cols, 0)
    assert spec.layout.deserialize(ours)["position"][0].view(np.uint64).tolist() == special.view(np.uint64).tolist()


_TEXT = st.text(alphabet=st.characters(codec="utf-8"), max_size=9)
_F64 = st.floats(allow_nan=False)


def _f64s(k: int) -> st.SearchStrategy:
    return hnp.arrays(np.float64, (k,), elements=_F64)


@st.composite
def _joint_states(draw: st.DrawFn) -> object:
    header = msg_class("std_msgs/msg/Header")(
        stamp=msg_class("builtin_interfaces/msg/Time")(sec=draw(st.integers(-2**31, 2**31 - 1)),
                                                       nanosec=draw(st.integers(0, 2**32 - 1))),
        frame_id=draw(_TEXT))
    names = draw(st.lists(_TEXT, max_size=6))
    lens = [draw(st.integers(0, 6)) for _ in range(3)]
    return msg_class("sensor_msgs/msg/JointState")(header=header, name=names, position=draw(_f64s(lens[0])),
                                                   velocity=draw(_f64s(lens[1])), effort=draw(_f64s(lens[2])))


@st.composite
def _latents(draw: st.DrawFn) -> object:
    dim, drives = draw(st.integers(0, 5)), draw(st.integers(0, 3))
    f32 = hnp.arrays(np.float32, (dim,), elements=st.floats(allow_nan=False, width=32))
    header = msg_class("std_msgs/msg/Header")(stamp=msg_class("builtin_interfaces/msg/Time")(sec=1, nanosec=2),
                                              frame_id=draw(_TEXT))
    return msg_class("oscdata_msgs/msg/LatentState")(
        header=header, mu=draw(f32), log_var=draw(f32), z=draw(f32),
        drive_dims=draw(hnp.arrays(np.uint32, (drives,))),
        drive_value=draw(hnp.arrays(np.float32, (drives,), elements=st.floats(allow_nan=False, width=32))),
        phase=draw(_F64), stance_counter=draw(st.integers(0, 2**32 - 1)))


@st.composite
def _feet(draw: st.DrawFn) -> object:
    def vec(kind: str) -> object:
        return msg_class(f"geometry_msgs/msg/{kind}")(x=draw(_F64), y=draw(_F64), z=draw(_F64))
    state = msg_class("oscdata_msgs/msg/FootState")
    feet = [state(name=draw(_TEXT), contact=draw(st.booleans()), force=vec("Vector3"), position=vec("Point"))
            for _ in range(draw(st.integers(0, 5)))]
    header = msg_class("std_msgs/msg/Header")(stamp=msg_class("builtin_interfaces/msg/Time")(sec=0, nanosec=0),
                                              frame_id=draw(_TEXT))
    return msg_class("oscdata_msgs/msg/FootStates")(header=header, feet=feet)


@st.composite
def _multi_arrays(draw: st.DrawFn) -> object:
    dim = msg_class("std_msgs/msg/MultiArrayDimension")
    dims = [dim(label=draw(_TEXT), size=draw(st.integers(0, 2**32 - 1)), stride=draw(st.integers(0, 2**32 - 1)))
            for _ in range(draw(st.integers(0, 3)))]
    layout = msg_class("std_msgs/msg/MultiArrayLayout")(dim=dims, data_offset=draw(st.integers(0, 9)))
    return msg_class("std_msgs/msg/Float64MultiArray")(layout=layout, data=draw(_f64s(draw(st.integers(0, 5)))))


@st.composite
def _tf_messages(draw: st.DrawFn) -> object:
    stamped = msg_class("geometry_msgs/msg/TransformStamped")
    transforms = []
    for _ in range(draw(st.integers(0, 3))):
        stamp = msg_class("builtin_interfaces/msg/Time")(sec=draw(st.integers(0, 9)), nanosec=7)
        header = msg_class("std_msgs/msg/Header")(stamp=stamp, frame_id=draw(_TEXT))
        t = msg_class("geometry_msgs/msg/Transform")(
            translation=msg_class("geometry_msgs/msg/Vector3")(x=draw(_F64), y=draw(_F64), z=draw(_F64)),
            rotation=msg_class("geometry_msgs/msg/Quaternion")(x=draw(_F64), y=draw(_F64), z=draw(_F64), w=draw(_F64)))
        transforms.append(stamped(header=header, child_frame_id=draw(_TEXT), transform=t))
    return msg_class("tf2_msgs/msg/TFMessage")(transforms=transforms)


def _values(layout: FixedLayout, reference: bytes) -> dict[str, np.ndarray]:
    """Slot values of a message, read from rosbags' own bytes at the slot offsets."""
    raw = np.frombuffer(reference, dtype=np.uint8)
    return {name: raw[s.offset:s.offset + s.nbytes].view(s.dtype).reshape(1, *s.shape)
            for name, s in layout.slots.items()}


@pytest.mark.parametrize("strategy", [_joint_states(), _latents(), _feet(), _multi_arrays(), _tf_messages()],
                         ids=["JointState", "LatentState", "FootStates", "Float64MultiArray", "TFMessage"])
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_random_structures_match_serialize_cdr(strategy: st.SearchStrategy, data: st.DataObject) -> None:
    msg = data.draw(strategy)
    typename = msg.__msgtype__
    reference = bytes(typestore().serialize_cdr(msg, typename))
    layout = FixedLayout(typestore(), typename, msg)
    assert layout.size == len(reference)
    assert bytes(layout.template) == reference
    # the numbers written at the slot offsets decode to the message rosbags deserialises
    ours = layout.serialize(_values(layout, reference), 1)
    assert bytes(ours[0]) == reference
    decoded = typestore().deserialize_cdr(reference, typename)
    again = FixedLayout(typestore(), typename, decoded)
    assert bytes(again.serialize(again.deserialize(ours), 1)[0]) == reference


def test_constant_bytes_are_checked() -> None:
    spec = topic_table(QUADRUPED)[0]
    rows = spec.layout.serialize({"position": np.ones((4, 12))}, 4).copy()
    assert spec.layout.first_mismatch(rows) == -1
    name_at = bytes(spec.layout.template).index(b"FR_hip_joint")
    rows[2, name_at] ^= 0x20  # FR_hip_joint -> fR_hip_joint
    assert spec.layout.first_mismatch(rows) == 2


def test_wrong_message_size_is_a_format_error() -> None:
    layout = topic_table(ARM)[0].layout
    with pytest.raises(FormatError, match="bytes"):
        layout.deserialize(np.zeros((2, layout.size + 4), dtype=np.uint8))


def test_schema_text_carries_dependent_types() -> None:
    text = schema_text("oscdata_msgs/msg/FootStates")
    assert text.startswith("std_msgs/Header header\noscdata_msgs/FootState[] feet\n")
    for dep in ("std_msgs/Header", "builtin_interfaces/Time", "oscdata_msgs/FootState", "geometry_msgs/Vector3",
                "geometry_msgs/Point"):
        assert f"{'=' * 80}\nMSG: {dep}\n" in text
