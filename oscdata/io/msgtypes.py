"""ROS 2 message types: a rosbags typestore with the standard types plus our ``oscdata_msgs``."""

from __future__ import annotations

from functools import cache
from importlib.resources import files

from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from ..errors import FormatError

#: The ROS 2 distribution whose standard message definitions the files carry.
STORE = Stores.ROS2_JAZZY
#: Package name of the message types defined in ``schemas/msg``.
PACKAGE = "oscdata_msgs"

_SEPARATOR = "=" * 80 + "\n"


@cache
def own_definitions() -> dict[str, str]:
    """Our message definitions as ``{"oscdata_msgs/msg/Name": msg text}``, from the packaged schemas."""
    root = files("oscdata._schemas").joinpath("msg")
    return {
        f"{PACKAGE}/msg/{entry.name.removesuffix('.msg')}": entry.read_text(encoding="utf-8")
        for entry in sorted(root.iterdir(), key=lambda e: e.name)
        if entry.name.endswith(".msg")
    }


@cache
def typestore() -> Typestore:
    """The shared typestore: ROS 2 Jazzy standard types and every ``oscdata_msgs`` type."""
    store = get_typestore(STORE)
    typs: dict = {}
    for name, text in own_definitions().items():
        typs.update(get_types_from_msg(text, name))
    store.register(typs)
    return store


@cache
def schema_text(typename: str) -> str:
    """The ``ros2msg`` schema of ``typename``: its definition and every dependent type after ``=====`` lines."""
    return typestore().generate_msgdef(typename, ros_version=2)[0]


def msg_class(typename: str) -> type:
    """The rosbags message class of ``typename``."""
    return typestore().types[typename]


def typestore_for_schemas(schemas: dict[str, tuple[str, str]]) -> Typestore:
    """A typestore able to decode messages of the given schemas ``{typename: (encoding, text)}``.

    Our shared typestore is reused when every schema text is the one it generates itself; files
    from elsewhere get a typestore built from their own embedded definitions, as AnyReader does.
    """
    if all(enc == "ros2msg" and name in typestore().fielddefs and text == schema_text(name)
           for name, (enc, text) in schemas.items()):
        return typestore()
    typs: dict = {}
    for name, (enc, text) in schemas.items():
        try:
            if enc == "ros2msg":
                typs.update(get_types_from_msg(text, name))
            elif enc in ("ros2idl", "omgidl"):
                parts = text.split(_SEPARATOR)[1:] if text.startswith(_SEPARATOR + "IDL: ") else [text]
                for part in parts:
                    typs.update(get_types_from_idl(part.split("\n", 1)[1] if part.startswith("IDL: ") else part))
            else:
                raise FormatError(f"schema {name!r} has encoding {enc!r}; expected ros2msg or ros2idl")
        except FormatError:
            raise
        except Exception as exc:  # rosbags raises several parser error types
            raise FormatError(f"schema {name!r} cannot be parsed: {exc}") from None
    store = get_typestore(Stores.EMPTY)
    store.register(typs)
    return store

