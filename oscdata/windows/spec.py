"""Window specifications (Eq. 1): history N, stride r, horizon M, contact horizon J, fields."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TypedDict, cast

from ..errors import OscError
from ..layout import Layout, get_layout

#: Width of each field once it is in the control frame: a quaternion becomes a 6-D rotation.
ROT6D = 6


class WindowSpecDict(TypedDict):
    """A :class:`WindowSpec` as plain data (in ``windows.json``, a model's ``config.json`` and TOML files)."""

    robot: str
    history: int
    stride: int
    horizon: int
    contact_horizon: int
    inputs: list[str]
    targets: list[str]
    action: str
    contact: str | None
    control_frame: bool
    val_fraction: float
    split_seed: int
    stats_max_windows: int
    extras: dict[str, Any]


@dataclass(frozen=True)
class WindowSpec:
    """Which samples and fields make one training example.

    Encoder input X_k = [x_{k-r(N-1)}, …, x_k] of ``inputs``; decoder targets
    X_k^+ = [x_k, x_{k+r}, …, x_{k+rM}] of ``targets``; contact targets S_k = the layout's
    contact field at k, k+r, …, k+r(J-1); the action a_k at k. With ``control_frame`` the base
    pose of every sample is expressed in the frame of the base at the window's oldest sample.
    """

    robot: str
    history: int
    stride: int
    horizon: int
    contact_horizon: int
    inputs: tuple[str, ...]
    targets: tuple[str, ...]
    action: str
    contact: str | None = None
    control_frame: bool = False
    val_fraction: float = 0.1
    split_seed: int = 0
    stats_max_windows: int = 50_000
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def layout(self) -> Layout:
        """The robot layout the spec refers to."""
        return get_layout(self.robot)

    @property
    def past_ticks(self) -> int:
        """Ticks before k the encoder window reaches back: r(N-1)."""
        return self.stride * (self.history - 1)

    @property
    def future_ticks(self) -> int:
        """Ticks after k the targets reach forward: r·max(M, J-1)."""
        return self.stride * max(self.horizon, self.contact_horizon - 1, 0)

    @property
    def span(self) -> int:
        """Ticks an episode needs for one window: past + future + 1."""
        return self.past_ticks + self.future_ticks + 1

    def validate(self) -> None:
        """Raise a clear error for impossible values or fields the layout lacks."""
        layout = self.layout
        for name, v, lo in (("history N", self.history, 1), ("stride r", self.stride, 1),
                            ("horizon M", self.horizon, 0), ("contact horizon J", self.contact_horizon, 0)):
            if not isinstance(v, int) or v < lo:
                raise OscError(f"window spec: {name} must be an integer ≥ {lo}, got {v!r}")
        for group, names in (("inputs", self.inputs), ("targets", self.targets), ("action", (self.action,))):
            for n in names:
                if n not in layout:
                    raise OscError(f"window spec: {group} names field {n!r}, which the {layout.robot} layout lacks "
                                   f"(fields: {', '.join(layout.names)})")
        if self.contact_horizon and not self.contact:
            raise OscError("window spec: contact horizon J > 0 needs a contact field")
        if self.contact and self.contact not in layout:
            raise OscError(f"window spec: contact field {self.contact!r} is not in the {layout.robot} layout")
        if self.control_frame and layout.base_pose is None:
            raise OscError(f"window spec: the {layout.robot} layout has no floating base for a control frame")
        if not 0.0 <= self.val_fraction < 1.0:
            raise OscError("window spec: val_fraction must be in [0, 1)")

    def feature_width(self, name: str) -> int:
        """Columns field ``name`` takes in a window (a control-frame quaternion takes 6)."""
        layout = self.layout
        if self.control_frame and layout.base_pose and name == layout.base_pose[1]:
            return ROT6D
        return layout.field(name).size

    def feature_names(self, names: tuple[str, ...]) -> list[str]:
        """Per-column names of the window features of ``names`` (one sample)."""
        layout = self.layout
        out: list[str] = []
        for n in names:
            if self.control_frame and layout.base_pose and n == layout.base_pose[1]:
                out += [f"base_rot6d.{i}" for i in range(ROT6D)]
            else:
                out += layout.element_names([n])
        return out

    def raw_fields(self) -> list[str]:
        """The layout fields a window needs, in layout order: inputs, targets and, for a control
        frame, the base pose (the columns of a window store's base array)."""
        layout = self.layout
        names = list(dict.fromkeys((*self.inputs, *self.targets)))
        if self.control_frame and layout.base_pose:
            names += [n for n in layout.base_pose if n not in names]
        return [n for n in layout.names if n in names]

    def to_dict(self) -> WindowSpecDict:
        """Plain data (for config.json and model cards)."""
        d = asdict(self)
        for k in ("inputs", "targets"):
            d[k] = list(d[k])
        return cast(WindowSpecDict, d)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> WindowSpec:
        """Inverse of :meth:`to_dict` (checks the result)."""
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(d) - known)
        if unknown:
            raise OscError(f"window spec: unknown key(s) {', '.join(unknown)}")
        d = dict(d)
        for k in ("inputs", "targets"):
            if k in d:
                d[k] = tuple(d[k])
        try:
            spec = cls(**d)
        except TypeError as exc:
            raise OscError(f"window spec: {exc}") from None
        spec.validate()
        return spec


def _preset(layout: Layout, **kw: Any) -> WindowSpec:
    vae = tuple(f.name for f in layout.vae_inputs)
    targets = tuple(f.name for f in layout.targets)
    return WindowSpec(robot=layout.robot, inputs=vae, targets=targets, action=layout.action.name,
                      contact=layout.contact_field, **kw)


def preset(name: str) -> WindowSpec:
    """The named preset (``trot``: f_enc 100 Hz → r 4, N 50, M 10, J 11; ``reach``: r 1, N 1, M 0)."""
    if name == "trot":
        spec = _preset(get_layout("a1"), history=50, stride=4, horizon=10, contact_horizon=11, control_frame=True)
    elif name == "reach":
        spec = _preset(get_layout("panda"), history=1, stride=1, horizon=0, contact_horizon=0)
    else:
        raise OscError(f"unknown window preset {name!r}; choose trot, reach or a .toml file")
    spec.validate()
    return spec


def load_spec(text: str) -> WindowSpec:
    """A preset name or the path of a TOML file with WindowSpec keys (``preset = "trot"`` to start from one)."""
    if not text.endswith(".toml"):
        return preset(text)
    path = Path(text)
    if not path.is_file():
        raise OscError(f"{path}: window spec file not found")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise OscError(f"{path}: not valid TOML ({exc})") from None
    base: Mapping[str, Any] = preset(raw.pop("preset")).to_dict() if "preset" in raw else {}
    return WindowSpec.from_dict({**base, **raw})
