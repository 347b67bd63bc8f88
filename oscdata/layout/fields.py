"""Field and layout types: what one control tick of a robot contains."""

from __future__ import annotations

from dataclasses import dataclass, field
from math import prod

import numpy as np


@dataclass(frozen=True)
class Field:
    """One named per-tick quantity of a robot state layout.

    ``shape`` is the per-tick shape (``()`` never occurs: scalars are ``(1,)``),
    ``elements`` names every element in C order (e.g. ``FR_hip`` or ``FR.x``), and the
    role flags say which fields the VAE sees, which are decoder targets, which is the
    action conditioning the decoder, and which describe the task environment (the goal)
    rather than the robot.
    """

    name: str
    shape: tuple[int, ...]
    unit: str
    frame: str
    dtype: str = "float32"
    elements: tuple[str, ...] = ()
    vae_input: bool = False
    target: bool = False
    action: bool = False
    environment: bool = False
    description: str = ""

    def __post_init__(self) -> None:
        if self.elements and len(self.elements) != self.size:
            raise ValueError(f"field {self.name}: {len(self.elements)} element names for size {self.size}")

    @property
    def size(self) -> int:
        """Number of scalar elements per tick."""
        return prod(self.shape)

    @property
    def np_dtype(self) -> np.dtype:
        """The numpy dtype arrays of this field must have."""
        return np.dtype(self.dtype)

    def element_names(self) -> list[str]:
        """Qualified element names, ``<field>.<element>`` (e.g. ``joint_pos.FR_hip``)."""
        if self.elements:
            return [f"{self.name}.{e}" for e in self.elements]
        if self.size == 1:
            return [self.name]
        return [f"{self.name}.{i}" for i in range(self.size)]


@dataclass(frozen=True)
class Layout:
    """A robot's state layout: ordered fields, control rate and robot metadata."""

    robot: str
    robot_type: str
    rate_hz: int
    fields: tuple[Field, ...]
    joint_names: tuple[str, ...]
    foot_names: tuple[str, ...] = ()
    contact_field: str | None = None
    #: (position field, xyzw quaternion field) of the floating base in the world, if the robot has one
    base_pose: tuple[str, str] | None = None
    task: str = ""
    extras: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"layout {self.robot}: duplicate field names")

    @property
    def names(self) -> list[str]:
        """Field names in layout order."""
        return [f.name for f in self.fields]

    def __contains__(self, name: object) -> bool:
        return any(f.name == name for f in self.fields)

    def field(self, name: str) -> Field:
        """The field called ``name``; a KeyError naming the layout's fields otherwise."""
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(f"layout {self.robot!r} has no field {name!r} (fields: {', '.join(self.names)})")

    def select(self, names: list[str] | tuple[str, ...]) -> list[Field]:
        """Fields by name, in the order given."""
        return [self.field(n) for n in names]

    @property
    def vae_inputs(self) -> list[Field]:
        """Fields the VAE encoder sees by default, in layout order."""
        return [f for f in self.fields if f.vae_input]

    @property
    def targets(self) -> list[Field]:
        """Fields the decoder predicts by default, in layout order."""
        return [f for f in self.fields if f.target]

    @property
    def environment(self) -> list[Field]:
        """Fields describing the task environment (e.g. the reach goal), in layout order."""
        return [f for f in self.fields if f.environment]

    @property
    def action(self) -> Field:
        """The action field (the commanded twist or the controller action)."""
        acts = [f for f in self.fields if f.action]
        if len(acts) != 1:
            raise ValueError(f"layout {self.robot}: expected exactly one action field")
        return acts[0]

    def slices(self, names: list[str] | tuple[str, ...]) -> dict[str, slice]:
        """Column slices of each named field in the flat concatenation of ``names``."""
        out: dict[str, slice] = {}
        start = 0
        for f in self.select(names):
            out[f.name] = slice(start, start + f.size)
            start += f.size
        return out

    def width(self, names: list[str] | tuple[str, ...]) -> int:
        """Width of the flat concatenation of the named fields."""
        return sum(f.size for f in self.select(names))

    def element_names(self, names: list[str] | tuple[str, ...]) -> list[str]:
        """Qualified element names of the flat concatenation of ``names``."""
        return [e for f in self.select(names) for e in f.element_names()]

    @property
    def dt(self) -> float:
        """Control period in seconds."""
        return 1.0 / self.rate_hz

    @property
    def period_ns(self) -> int:
        """Control period in integer nanoseconds (exact for the rates used here)."""
        if 1_000_000_000 % self.rate_hz:
            raise ValueError(f"rate {self.rate_hz} Hz has no integer nanosecond period")
        return 1_000_000_000 // self.rate_hz

    def describe(self) -> list[dict[str, object]]:
        """The layout as plain data (for manifests, model cards and ``osc`` tables)."""
        return [
            {
                "name": f.name,
                "shape": list(f.shape),
                "dtype": f.dtype,
                "unit": f.unit,
                "frame": f.frame,
                "vae_input": f.vae_input,
                "target": f.target,
                "action": f.action,
                "environment": f.environment,
                "description": f.description,
            }
            for f in self.fields
        ]
