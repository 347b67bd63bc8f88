"""Topic table: which layout fields go to which ROS 2 topic and message field.

Every table is derived from a :class:`~oscdata.layout.Layout`: joint names, foot names, field
shapes, frames and element names all come from the layout, so the mapping of a field element to
a message element is looked up by name (``FR.x`` → ``feet[0].force`` x), never by a hard-coded
column. Each topic is a :class:`TopicSpec` with an example message (which fixes strings and
sequence lengths, hence the CDR byte layout of every message on the channel) and
:class:`FieldMap` entries that move elements between source arrays and message slots.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ...errors import DataError
from ...layout import Episode, Field, Layout
from ..msgtypes import PACKAGE, msg_class, typestore
from .cdr import FixedLayout

XYZ = ("x", "y", "z")
XYZW = ("x", "y", "z", "w")
#: Frame of the robot base, the child of ``world`` on ``/tf``.
BASE_FRAME = "base"
LATENT_TOPIC = "/latent"
LATENT_TYPE = f"{PACKAGE}/msg/LatentState"
#: Stamps must stay below this: ``builtin_interfaces/Time`` holds int32 seconds.
MAX_STAMP_NS = 2**31 * 1_000_000_000
#: Name of the metadata record that describes an episode file's episode (robot, rate, task, meta).
EPISODE_METADATA = "oscdata.episode"


@dataclass(frozen=True)
class FieldMap:
    """Elements ``src`` of source array ``source`` (flattened per tick) sit at elements ``dst`` of ``slot``.

    ``dst`` is ``None`` for a scalar slot (then ``src`` has one element).
    """

    slot: str
    source: str
    src: tuple[int, ...]
    dst: tuple[int, ...] | None = None


@dataclass(frozen=True, eq=False)
class TopicSpec:
    """One topic: message type, example message, slot maps and the per-tick shapes of its sources.

    ``stamp`` is the path of the ``builtin_interfaces/Time`` set to each message's stamp (``None``
    for header-less types such as ``std_msgs/Float64``); ``write_only`` topics are derived data
    (``/tf``) that readers do not need to rebuild the sources.
    """

    topic: str
    msgtype: str
    example: object = field(repr=False)
    maps: tuple[FieldMap, ...]
    sources: Mapping[str, tuple[tuple[int, ...], str]]
    stamp: str | None = "header.stamp"
    write_only: bool = False
    description: str = ""

    @cached_property
    def layout(self) -> FixedLayout:
        """The fixed CDR layout of every message on this topic."""
        return FixedLayout(typestore(), self.msgtype, self.example)

    @cached_property
    def _by_slot(self) -> dict[str, list[FieldMap]]:
        out: dict[str, list[FieldMap]] = {}
        for m in self.maps:
            out.setdefault(m.slot, []).append(m)
        return out

    def columns(self, arrays: Mapping[str, np.ndarray], stamps_ns: np.ndarray) -> dict[str, np.ndarray]:
        """Slot columns of ``len(stamps_ns)`` messages from the source arrays (rows aligned with the stamps)."""
        n = len(stamps_ns)
        cols: dict[str, np.ndarray] = {}
        if self.stamp:
            sec, nsec = np.divmod(np.asarray(stamps_ns, dtype=np.int64), 1_000_000_000)
            cols[f"{self.stamp}.sec"] = sec
            cols[f"{self.stamp}.nanosec"] = nsec
        for slot, maps in self._by_slot.items():
            shape = self.layout.slots[slot].shape
            if not shape:
                (m,) = maps
                cols[slot] = _flat(arrays[m.source], n)[:, m.src[0]]
                continue
            count = shape[0]
            if len(maps) == 1 and maps[0].dst == tuple(range(count)):
                cols[slot] = _take(_flat(arrays[maps[0].source], n), maps[0].src)
                continue
            buf = np.empty((n, count), dtype=self.layout.slots[slot].dtype.newbyteorder("="))
            buf[:] = self.layout.default(slot)
            for m in maps:
                assert m.dst is not None
                buf[:, list(m.dst)] = _take(_flat(arrays[m.source], n), m.src)
            cols[slot] = buf
        return cols

    def recover(self, raw: Mapping[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
        """Source arrays (shape ``(n, *shape)``, source dtype) rebuilt from raw slot columns."""
        out = {name: np.zeros((n, int(np.prod(shape, dtype=np.int64))), dtype=dtype)
               for name, (shape, dtype) in self.sources.items()}
        for m in self.maps:
            col = np.asarray(raw[m.slot])[:n]
            if m.dst is None:
                out[m.source][:, m.src[0]] = col
            else:
                out[m.source][:, list(m.src)] = col[:, list(m.dst)]
        return {name: out[name].reshape((n, *shape)) for name, (shape, _) in self.sources.items()}


@dataclass
class TopicData:
    """Messages of one topic as arrays: ``arrays[source]`` has one row per stamp (or no time axis
    for a value repeated in every message). Float sources with NaN or inf are a :class:`DataError`.
    """

    spec: TopicSpec
    arrays: Mapping[str, np.ndarray]
    stamps_ns: np.ndarray
    check_finite: bool = True

    def __post_init__(self) -> None:
        topic = self.spec.topic
        stamps = np.asarray(self.stamps_ns)
        if stamps.ndim != 1 or stamps.dtype.kind not in "iu":
            raise DataError(f"topic {topic}: stamps must be a 1-D integer array of nanoseconds")
        stamps = stamps.astype(np.int64, copy=False)
        if len(stamps) and (stamps[0] < 0 or (np.diff(stamps) < 0).any()):
            raise DataError(f"topic {topic}: stamps must be non-negative and non-decreasing")
        if len(stamps) and stamps[-1] >= MAX_STAMP_NS:
            raise DataError(f"topic {topic}: stamp {int(stamps[-1])} ns does not fit a ROS time (int32 seconds)")
        self.stamps_ns = stamps
        n = len(stamps)
        clean: dict[str, np.ndarray] = {}
        for name, (shape, dtype) in self.spec.sources.items():
            if name not in self.arrays:
                raise DataError(f"topic {topic}: missing array {name!r}")
            arr = np.asarray(self.arrays[name])
            if arr.shape == shape or (shape == (1,) and arr.ndim == 0):
                arr = np.broadcast_to(arr.reshape(shape), (n, *shape))
            elif shape == (1,) and arr.shape == (n,):
                arr = arr[:, None]
            if arr.shape != (n, *shape):
                want = ", ".join(map(str, (n, *shape)))
                raise DataError(f"topic {topic}: {name} has shape {arr.shape}, expected ({want})")
            if arr.dtype.kind not in "biuf":
                raise DataError(f"topic {topic}: {name} has non-numeric dtype {arr.dtype}")
            if self.check_finite and arr.dtype.kind == "f":
                bad = ~np.isfinite(arr.reshape(n, -1)).all(axis=1)
                if bad.any():
                    raise DataError(f"topic {topic}: {name} has NaN or inf at message {int(np.argmax(bad))}")
            if np.dtype(dtype).kind in "iu" and arr.dtype.kind == "f":
                raise DataError(f"topic {topic}: {name} must be integer, got {arr.dtype}")
            clean[name] = arr
        self.arrays = clean

    def __len__(self) -> int:
        return len(self.stamps_ns)


def _flat(arr: np.ndarray, n: int) -> np.ndarray:
    return arr.reshape(n, -1)


def _take(flat: np.ndarray, idx: tuple[int, ...]) -> np.ndarray:
    if idx == tuple(range(idx[0], idx[0] + len(idx))):
        return flat[:, idx[0]:idx[0] + len(idx)]
    return flat[:, list(idx)]


# -- message construction -------------------------------------------------------------------------

def _header(frame: str) -> object:
    return msg_class("std_msgs/msg/Header")(stamp=msg_class("builtin_interfaces/msg/Time")(sec=0, nanosec=0),
                                            frame_id=frame)


def _vec(kind: str = "Vector3") -> object:
    return msg_class(f"geometry_msgs/msg/{kind}")(x=0.0, y=0.0, z=0.0)


def _quat() -> object:
    return msg_class("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=0.0, w=1.0)


def _index(f: Field, element: str) -> int:
    """Flat index of a named element of a field (``FR.x``, ``vx``, ``w``)."""
    if element not in f.elements:
        raise DataError(f"field {f.name} has no element {element!r} (elements: {', '.join(f.elements)})")
    return f.elements.index(element)


def _axes_map(slot: str, f: Field, axes: tuple[str, ...], prefix: str = "") -> FieldMap:
    """Map the field's elements named ``prefix + axis`` onto the slot's members in ``axes`` order."""
    if not f.elements and not prefix and f.size == len(axes):
        return FieldMap(slot, f.name, tuple(range(f.size)), tuple(range(len(axes))))
    return FieldMap(slot, f.name, tuple(_index(f, prefix + a) for a in axes), tuple(range(len(axes))))


def _all(slot: str, f: Field) -> FieldMap:
    return FieldMap(slot, f.name, tuple(range(f.size)), tuple(range(f.size)))


def _sources(*fields: Field) -> dict[str, tuple[tuple[int, ...], str]]:
    return {f.name: (f.shape, f.dtype) for f in fields}


def _joint_states(layout: Layout) -> TopicSpec:
    pos = layout.field("joint_pos")
    vel = layout.field("joint_vel") if "joint_vel" in layout else None
    eff = layout.field("joint_torque") if "joint_torque" in layout else None
    joints = len(layout.joint_names)
    for f in (pos, vel, eff):
        if f is not None and f.size != joints:
            raise DataError(f"layout {layout.robot}: field {f.name} has {f.size} elements for {joints} joint names")
    example = msg_class("sensor_msgs/msg/JointState")(
        header=_header(""), name=list(layout.joint_names),
        position=np.zeros(joints), velocity=np.zeros(joints if vel else 0), effort=np.zeros(joints if eff else 0))
    maps = [_all("position", pos)]
    maps += [_all("velocity", vel)] if vel else []
    maps += [_all("effort", eff)] if eff else []
    return TopicSpec("/joint_states", "sensor_msgs/msg/JointState", example, tuple(maps),
                     _sources(*(f for f in (pos, vel, eff) if f)), description="joint positions, velocities, efforts")


def _pose(topic: str, pos: Field, quat: Field, description: str) -> TopicSpec:
    pose = msg_class("geometry_msgs/msg/Pose")(position=_vec("Point"), orientation=_quat())
    example = msg_class("geometry_msgs/msg/PoseStamped")(header=_header(pos.frame), pose=pose)
    maps = (_axes_map("pose.position", pos, XYZ), _axes_map("pose.orientation", quat, XYZW))
    return TopicSpec(topic, "geometry_msgs/msg/PoseStamped", example, maps, _sources(pos, quat),
                     description=description)


def _base_twist(layout: Layout) -> TopicSpec:
    lin, ang = layout.field("base_lin_vel"), layout.field("base_ang_vel")
    example = msg_class("geometry_msgs/msg/TwistStamped")(
        header=_header(lin.frame), twist=msg_class("geometry_msgs/msg/Twist")(linear=_vec(), angular=_vec()))
    maps = (_axes_map("twist.linear", lin, XYZ), _axes_map("twist.angular", ang, XYZ))
    return TopicSpec("/base/twist", "geometry_msgs/msg/TwistStamped", example, maps, _sources(lin, ang),
                     description="base linear and angular velocity in the base frame")


def _vector3(topic: str, f: Field, description: str) -> TopicSpec:
    example = msg_class("geometry_msgs/msg/Vector3Stamped")(header=_header(f.frame), vector=_vec())
    return TopicSpec(topic, "geometry_msgs/msg/Vector3Stamped", example, (_axes_map("vector", f, XYZ),),
                     _sources(f), description=description)


def _feet(layout: Layout) -> TopicSpec:
    pos, force = layout.field("foot_pos"), layout.field("contact_force")
    contact = layout.field(layout.contact_field or "contact")
    state = msg_class(f"{PACKAGE}/msg/FootState")
    example = msg_class(f"{PACKAGE}/msg/FootStates")(
        header=_header(pos.frame),
        feet=[state(name=foot, contact=False, force=_vec(), position=_vec("Point")) for foot in layout.foot_names])
    maps: list[FieldMap] = []
    for i, foot in enumerate(layout.foot_names):
        maps.append(FieldMap(f"feet[{i}].contact", contact.name, (_index(contact, foot),)))
        maps.append(_axes_map(f"feet[{i}].force", force, XYZ, prefix=f"{foot}."))
        maps.append(_axes_map(f"feet[{i}].position", pos, XYZ, prefix=f"{foot}."))
    return TopicSpec("/feet", f"{PACKAGE}/msg/FootStates", example, tuple(maps), _sources(contact, force, pos),
                     description="per foot: contact state, ground reaction force (world), toe position (base)")


def _cmd_vel(f: Field) -> TopicSpec:
    example = msg_class("geometry_msgs/msg/TwistStamped")(
        header=_header(f.frame), twist=msg_class("geometry_msgs/msg/Twist")(linear=_vec(), angular=_vec()))
    groups: dict[str, tuple[list[int], list[int]]] = {"twist.linear": ([], []), "twist.angular": ([], [])}
    for i, e in enumerate(f.elements):
        if len(e) != 2 or e[0] not in "vw" or e[1] not in XYZ:
            raise DataError(f"field {f.name}: element {e!r} is not a twist component (vx .. wz)")
        src, dst = groups["twist.linear" if e[0] == "v" else "twist.angular"]
        src.append(i)
        dst.append(XYZ.index(e[1]))
    maps = tuple(FieldMap(slot, f.name, tuple(src), tuple(dst)) for slot, (src, dst) in groups.items() if src)
    return TopicSpec("/cmd_vel", "geometry_msgs/msg/TwistStamped", example, maps, _sources(f),
                     description="commanded base twist")


def _tf(pos: Field, quat: Field, child: str) -> TopicSpec:
    transform = msg_class("geometry_msgs/msg/TransformStamped")(
        header=_header(pos.frame), child_frame_id=child,
        transform=msg_class("geometry_msgs/msg/Transform")(translation=_vec(), rotation=_quat()))
    example = msg_class("tf2_msgs/msg/TFMessage")(transforms=[transform])
    maps = (_axes_map("transforms[0].transform.translation", pos, XYZ),
            _axes_map("transforms[0].transform.rotation", quat, XYZW))
    return TopicSpec("/tf", "tf2_msgs/msg/TFMessage", example, maps, _sources(pos, quat),
                     stamp="transforms[0].header.stamp", write_only=True,
                     description=f"{pos.frame} -> {child} transform from the base pose")


def _base_frame(layout: Layout) -> str:
    """The base frame's name: the frame of the base velocity where the layout has one."""
    return layout.field("base_lin_vel").frame if "base_lin_vel" in layout else BASE_FRAME


def _wrench(topic: str, f: Field, description: str) -> TopicSpec:
    example = msg_class("geometry_msgs/msg/WrenchStamped")(
        header=_header(f.frame), wrench=msg_class("geometry_msgs/msg/Wrench")(force=_vec(), torque=_vec()))
    return TopicSpec(topic, "geometry_msgs/msg/WrenchStamped", example, (_axes_map("wrench.force", f, XYZ),),
                     _sources(f), description=description)


def _point(topic: str, f: Field, description: str) -> TopicSpec:
    example = msg_class("geometry_msgs/msg/PointStamped")(header=_header(f.frame), point=_vec("Point"))
    return TopicSpec(topic, "geometry_msgs/msg/PointStamped", example, (_axes_map("point", f, XYZ),),
                     _sources(f), description=description)


def _scalar(topic: str, f: Field, description: str) -> TopicSpec:
    msgtype = "std_msgs/msg/Bool" if f.dtype == "bool" else "std_msgs/msg/Float64"
    example = msg_class(msgtype)(data=False if f.dtype == "bool" else 0.0)
    return TopicSpec(topic, msgtype, example, (FieldMap("data", f.name, (0,)),), _sources(f), stamp=None,
                     description=description)


def _multi_array(topic: str, f: Field, description: str) -> TopicSpec:
    """``std_msgs/Float64MultiArray`` (``UInt8MultiArray`` for bool) with one dimension per field axis."""
    msgtype = "std_msgs/msg/UInt8MultiArray" if f.dtype == "bool" else "std_msgs/msg/Float64MultiArray"
    dim = msg_class("std_msgs/msg/MultiArrayDimension")
    strides = [int(np.prod(f.shape[i:], dtype=np.int64)) for i in range(len(f.shape))]
    labels = [f.name] + [f"{f.name}_{i}" for i in range(1, len(f.shape))]
    dims = [dim(label=lab, size=size, stride=stride)
            for lab, size, stride in zip(labels, f.shape, strides, strict=True)]
    layout = msg_class("std_msgs/msg/MultiArrayLayout")(dim=dims, data_offset=0)
    data = np.zeros(f.size, dtype=np.uint8 if f.dtype == "bool" else np.float64)
    example = msg_class(msgtype)(layout=layout, data=data)
    return TopicSpec(topic, msgtype, example, (_all("data", f),), _sources(f), stamp=None, description=description)


# -- the table ------------------------------------------------------------------------------------

_Rule = tuple[tuple[str, ...], Callable[[Layout], TopicSpec]]

_RULES: tuple[_Rule, ...] = (
    (("joint_pos",), _joint_states),
    (("base_pos", "base_quat"), lambda lay: _pose("/base/pose", lay.field("base_pos"), lay.field("base_quat"),
                                                  "base pose in the world")),
    (("base_lin_vel", "base_ang_vel"), _base_twist),
    (("gravity",), lambda lay: _vector3("/base/gravity", lay.field("gravity"), "unit gravity direction, base frame")),
    (("foot_pos", "contact_force"), _feet),
    (("cmd_twist",), lambda lay: _cmd_vel(lay.field("cmd_twist"))),
    (("base_pos", "base_quat"), lambda lay: _tf(lay.field("base_pos"), lay.field("base_quat"), _base_frame(lay))),
    (("push_force",), lambda lay: _wrench("/push", lay.field("push_force"), "external force applied to the base")),
    (("gait_phase",), lambda lay: _scalar("/expert/gait_phase", lay.field("gait_phase"), "expert gait phase")),
    (("ee_pos", "ee_quat"), lambda lay: _pose("/ee/pose", lay.field("ee_pos"), lay.field("ee_quat"),
                                              "end-effector pose in the robot base frame")),
    (("goal_pos",), lambda lay: _point("/goal", lay.field("goal_pos"), "reach goal position")),
    (("action",), lambda lay: _multi_array("/action", lay.field("action"), "controller action")),
    (("success",), lambda lay: _scalar("/success", lay.field("success"), "goal reached and settled")),
)

_TABLES: dict[int, tuple[Layout, tuple[TopicSpec, ...]]] = {}


def topic_table(layout: Layout) -> tuple[TopicSpec, ...]:
    """The topics of ``layout``, in channel order.

    Fields no standard topic covers go to ``/state/<field>`` as ``std_msgs/Float64MultiArray``
    (``UInt8MultiArray`` for bool), so every element of every field is on exactly one readable topic.
    """
    cached = _TABLES.get(id(layout))
    if cached is not None and cached[0] is layout:
        return cached[1]
    specs = [rule(layout) for needs, rule in _RULES if all(n in layout for n in needs)]
    covered: dict[str, list[int]] = {}
    for spec in specs:
        if spec.write_only:
            continue
        for m in spec.maps:
            covered.setdefault(m.source, []).extend(m.src)
    for f in layout.fields:
        got = sorted(covered.get(f.name, []))
        if not got:
            specs.append(_multi_array(f"/state/{f.name}", f, f.description))
        elif got != list(range(f.size)):
            raise DataError(f"layout {layout.robot}: topics cover elements {got} of field {f.name} "
                            f"(size {f.size}); each element must be on exactly one topic")
    table = tuple(specs)
    _TABLES[id(layout)] = (layout, table)
    return table


def episode_topics(episode: Episode) -> list[TopicData]:
    """The episode's messages per topic (stamps ``k * period_ns`` from the episode start)."""
    stamps = episode.stamps_ns()
    return [TopicData(spec, {name: episode.data[name] for name in spec.sources}, stamps, check_finite=False)
            for spec in topic_table(episode.layout)]


def latent_spec(latent_dim: int, drive_count: int) -> TopicSpec:
    """``/latent`` (``oscdata_msgs/LatentState``) for a ``latent_dim`` latent with ``drive_count`` drive dims."""
    if latent_dim < 1 or drive_count < 0:
        raise DataError(f"latent_dim must be >= 1 and drive_count >= 0, got {latent_dim} and {drive_count}")
    f32 = np.zeros(latent_dim, dtype=np.float32)
    example = msg_class(LATENT_TYPE)(
        header=_header(""), mu=f32, log_var=f32.copy(), z=f32.copy(),
        drive_dims=np.zeros(drive_count, dtype=np.uint32), drive_value=np.zeros(drive_count, dtype=np.float32),
        phase=0.0, stance_counter=0)
    vectors = {"mu": latent_dim, "log_var": latent_dim, "z": latent_dim,
               "drive_dims": drive_count, "drive_value": drive_count}
    dtypes = {"drive_dims": "uint32", "phase": "float64", "stance_counter": "uint32"}
    maps = [FieldMap(name, name, tuple(range(k)), tuple(range(k))) for name, k in vectors.items() if k]
    maps += [FieldMap("phase", "phase", (0,)), FieldMap("stance_counter", "stance_counter", (0,))]
    sources = {name: ((k,), dtypes.get(name, "float32")) for name, k in vectors.items() if k}
    sources |= {"phase": ((1,), "float64"), "stance_counter": ((1,), "uint32")}
    return TopicSpec(LATENT_TOPIC, LATENT_TYPE, example, tuple(maps), sources,
                     description="latent state of a deployed beta-VAE controller")


def latent_topic(mu: np.ndarray, log_var: np.ndarray, z: np.ndarray, drive_dims: np.ndarray,
                 drive_value: np.ndarray, phase: np.ndarray, stance_counter: np.ndarray,
                 stamps_ns: np.ndarray) -> TopicData:
    """``/latent`` messages from arrays: ``mu``, ``log_var``, ``z`` of shape (T, latent_dim),
    ``drive_dims`` (drive_count,) or (T, drive_count), ``drive_value`` (T, drive_count), ``phase`` and
    ``stance_counter`` (T,), ``stamps_ns`` (T,) nanoseconds from the episode start.
    """
    mu = np.asarray(mu)
    drive_dims = np.asarray(drive_dims)
    if mu.ndim != 2:
        raise DataError(f"topic {LATENT_TOPIC}: mu must have shape (T, latent_dim), got {mu.shape}")
    drive_count = drive_dims.shape[-1] if drive_dims.ndim else 0
    spec = latent_spec(mu.shape[1], drive_count)
    arrays = {"mu": mu, "log_var": log_var, "z": z, "drive_dims": drive_dims, "drive_value": drive_value,
              "phase": phase, "stance_counter": stance_counter}
    if not drive_count:
        arrays = {k: v for k, v in arrays.items() if k not in ("drive_dims", "drive_value")}
    return TopicData(spec, arrays, np.asarray(stamps_ns))
