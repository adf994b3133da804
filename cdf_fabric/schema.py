"""Wire schemas as msgspec Structs, with strict validation.

A message is a `Message` subclass whose fields are annotated with bounded
types (`Float`, `Int`, `Str`, `Choice`, `Array`, `Map`) and described with
`wire(doc, unit)`; the schema version is the struct tag (`tag=N`), written on
the wire as the field `v`.  Cross-field rules go in `__post_init__` (call
`super().__post_init__()` first), which msgspec runs on construction and on
decode.  A new field or a changed meaning needs a new version.

`encode` packs an instance as a msgpack map and checks it with exactly the
receivers' rules (msgspec does not validate on construction or encode);
`decode` turns bytes into an instance and raises `MessageError` (never
anything else), whose `reason` token is the drop-counter name.

Every payload carries the same header:
  v       schema version (int)
  seq     per-publisher sequence number (int, starts at 0)
  src_ns  wall-clock time (ns) of the measurement this message derives from,
          copied unchanged through every hop so latency can be measured end to end
  pub_ns  wall-clock time (ns) at which this hop published it
  pid     producer id of the publisher, whose liveliness token is
          producer/<key>/<pid> (see cdf_fabric.producers)
"""

from __future__ import annotations

import functools
import math
import re
import sys
from typing import Annotated, Any, ClassVar, Literal

import msgspec
from msgspec import Meta

from .errors import MessageError

UINT64_MAX = 2**64 - 1          # the largest msgpack integer: the implicit upper bound of every int
INT64_MAX = 2**63 - 1
FLOAT_MAX = sys.float_info.max  # the implicit bound of every float: NaN and inf never pass
MAX_VERSION = 65535
MAX_STR = 256
MAX_ARRAY = 64
MAX_MAP = 128
MAX_PAYLOAD = 64 * 1024          # every message, unless its class sets a larger MAX_PAYLOAD_BYTES (images)


# ---- field types ---------------------------------------------------------
def Float(lo: float = -FLOAT_MAX, hi: float = FLOAT_MAX) -> Any:  # noqa: N802 (reads as a type)
    """A finite float64 in [lo, hi] (always bounded, so NaN and inf are refused)."""
    return Annotated[float, Meta(ge=lo, le=hi)]


def Int(lo: int = 0, hi: int | None = None) -> Any:  # noqa: N802
    """An integer in [lo, hi]; without `hi`, up to the msgpack maximum (2**64 - 1)."""
    return Annotated[int, Meta(ge=lo, le=hi)] if hi is not None else Annotated[int, Meta(ge=lo)]


Str = Annotated[str, Meta(max_length=MAX_STR)]
Bool = bool


def Bytes(max_length: int) -> Any:  # noqa: N802
    """Opaque binary (msgpack bin), at most `max_length` bytes (an encoded image)."""
    return Annotated[bytes, Meta(max_length=max_length)]


def Choice(*values: str) -> Any:  # noqa: N802
    """A string that must be one of `values`."""
    return Literal[values]


def Array(item: Any, length: int | tuple[int, ...] | None = None, same_length_as: str | None = None) -> Any:  # noqa: N802
    """A list of `item`: an exact length, one of several lengths, the length of another field, or 0..MAX_ARRAY."""
    if isinstance(length, int):
        return Annotated[list[item], Meta(min_length=length, max_length=length)]
    extra: dict[str, Any] = {}
    lo, hi = 0, MAX_ARRAY
    if isinstance(length, tuple):
        lo, hi = min(length), max(length)
        extra["lengths"] = tuple(sorted(length))
    if same_length_as is not None:
        extra["same_length_as"] = same_length_as
    return Annotated[list[item], Meta(min_length=lo, max_length=hi, extra=extra or None)]


def Map(value: Any) -> Any:  # noqa: N802
    """A map of short strings to `value`, at most MAX_MAP entries."""
    return Annotated[dict[Str, value], Meta(max_length=MAX_MAP)]


def wire(doc: str, unit: str = "") -> Meta:
    """What a field means and its SI unit, as keyexprs.md shows them."""
    return Meta(description=doc, extra={"unit": unit} if unit else None)


# ---- the message base ------------------------------------------------------
class _Version:
    """`Message.VERSION`: the struct tag, which msgspec writes as `v` and checks on decode."""

    def __get__(self, obj: object, cls: type) -> int:
        tag = cls.__struct_config__.tag
        if isinstance(tag, bool) or not isinstance(tag, int) or not 0 <= tag <= MAX_VERSION:
            raise TypeError(f"{cls.__name__}: declare the schema version as tag=<0..{MAX_VERSION}>")
        return tag


class Message(msgspec.Struct, kw_only=True, forbid_unknown_fields=True, tag_field="v"):
    """Base of every wire message; the header (seq, src_ns, pub_ns, pid) is filled by the publisher.

    Subclass as `class X(Message, kw_only=True, tag=VERSION)` with a
    `SCHEMA: ClassVar[str]` name.
    """

    SCHEMA: ClassVar[str] = ""
    VERSION: ClassVar[int] = _Version()  # type: ignore[assignment]
    MAX_PAYLOAD_BYTES: ClassVar[int] = MAX_PAYLOAD

    seq: Annotated[Int(0), wire("per-publisher sequence number")] = 0
    src_ns: Annotated[Int(0, INT64_MAX), wire("source sample time (wall clock), carried through hops", "ns")] = 0
    pub_ns: Annotated[Int(0, INT64_MAX), wire("time this hop published (wall clock)", "ns")] = 0
    pid: Annotated[Str, wire("producer id of the publisher (its token: producer/<key>/<pid>)")] = ""

    def __post_init__(self) -> None:
        """Length rules tying arrays together (from the field metadata); subclasses add their own."""
        for name, lengths, other in _length_rules(type(self)):
            n = len(getattr(self, name))
            if lengths is not None and n not in lengths:
                raise MessageError("length", f"{name} has {n} items, expected one of {lengths}")
            if other is not None and n != len(getattr(self, other)):
                raise MessageError("length", f"{name} has {n} items, {other} has {len(getattr(self, other))}")

    def to_dict(self) -> dict[str, Any]:
        """The payload as plain builtins (header and `v` included), as it goes on the wire."""
        return msgspec.to_builtins(self, builtin_types=(bytes,), enc_hook=_plain)

    def encode(self) -> bytes:
        """Pack as msgpack after the receivers' checks. Raises MessageError on invalid content."""
        try:
            payload = _ENCODER.encode(self)
        except OverflowError as exc:
            raise MessageError("range", f"{self.SCHEMA}: {exc}") from exc
        except (TypeError, ValueError) as exc:
            raise MessageError("type", f"{self.SCHEMA}: {exc}") from exc
        _check(type(self), payload)
        return payload


def _plain(obj: Any) -> Any:
    """numpy arrays and scalars -> builtins (msgspec's encode hook)."""
    tolist = getattr(obj, "tolist", None)
    if tolist is None:
        raise TypeError(f"cannot encode a {type(obj).__name__}")
    return tolist()


_ENCODER = msgspec.msgpack.Encoder(enc_hook=_plain)


@functools.cache
def _length_rules(cls: type[Message]) -> tuple[tuple[str, tuple[int, ...] | None, str | None], ...]:
    rules = []
    for f in msgspec.inspect.type_info(cls).fields:
        extra = getattr(f.type, "extra", None) or {}
        if "lengths" in extra or "same_length_as" in extra:
            rules.append((f.name, extra.get("lengths"), extra.get("same_length_as")))
    return tuple(rules)


@functools.cache
def _decoder(cls: type[Message]) -> msgspec.msgpack.Decoder:
    return msgspec.msgpack.Decoder(cls)


class _Header(msgspec.Struct):
    """First pass of a decode: version and header presence, other fields skipped."""

    v: Any = msgspec.UNSET
    seq: Any = msgspec.UNSET
    src_ns: Any = msgspec.UNSET
    pub_ns: Any = msgspec.UNSET
    pid: Any = msgspec.UNSET


_HEADER_DECODER = msgspec.msgpack.Decoder(_Header)
_HEADER_NAMES = ("seq", "src_ns", "pub_ns", "pid")


def decode(cls: type[Message], payload: bytes) -> Message:
    """Decode and validate msgpack `payload` as a `cls` message; raise MessageError."""
    if len(payload) > cls.MAX_PAYLOAD_BYTES:
        raise MessageError("too_large", f"{len(payload)} bytes, more than {cls.MAX_PAYLOAD_BYTES}")
    try:
        head = _HEADER_DECODER.decode(payload)
    except msgspec.DecodeError as err:
        raise _classify(err, payload) from err
    if type(head.v) is not int or head.v != cls.VERSION:
        shown = None if head.v is msgspec.UNSET else head.v
        raise MessageError("version", f"{cls.SCHEMA} version {shown!r}, this build speaks {cls.VERSION}")
    for name in _HEADER_NAMES:
        if getattr(head, name) is msgspec.UNSET:
            raise MessageError("missing_field", f"{cls.SCHEMA} lacks {name!r}")
    return _check(cls, payload)


def _check(cls: type[Message], payload: bytes) -> Message:
    if len(payload) > cls.MAX_PAYLOAD_BYTES:
        raise MessageError("too_large", f"{len(payload)} bytes, more than {cls.MAX_PAYLOAD_BYTES}")
    try:
        return _decoder(cls).decode(payload)
    except msgspec.DecodeError as err:
        raise _classify(err, payload, cls.SCHEMA) from err


_EXPECTED = re.compile(r"Expected `(\w+)`(.*?)(?: - at `(.+)`)?$")
_PATH = re.compile(r"^\$\.(\w+)(?:\[(\d+|\.\.\.)\])?")


def _classify(err: msgspec.DecodeError, payload: bytes, schema: str = "") -> MessageError:
    """The reason token for a msgspec error (its text is stable across msgspec versions)."""
    if isinstance(err.__cause__, MessageError):   # raised by a __post_init__ rule
        return err.__cause__
    text = str(err)
    where = f"{schema}: {text}" if schema else text
    if not isinstance(err, msgspec.ValidationError):
        return MessageError("malformed", f"not msgpack: {text}")
    if text.startswith("Object missing required field"):
        return MessageError("missing_field", where)
    if text.startswith("Object contains unknown field"):
        return MessageError("unknown_field", where)
    if text.startswith("Invalid enum value"):
        return MessageError("range", where)
    if text.endswith("- at `$.v`"):
        return MessageError("version", where)
    match = _EXPECTED.match(text)
    if match is None:
        return MessageError("type", where)
    kind, rest, path = match.groups()
    if path is None and kind == "object" and "got" in rest:
        return MessageError("not_a_map", f"payload is not a map: {text}")
    if "got" in rest:
        return MessageError("type", where)
    if "length" in rest:
        return MessageError("length", where)
    if kind == "float" and path is not None and _non_finite_at(payload, path):
        return MessageError("non_finite", where)
    return MessageError("range", where)


def _non_finite_at(payload: bytes, path: str) -> bool:
    """Whether the float msgspec refused at `path` ($.name, $.name[i], $.name[...]) is NaN or inf."""
    match = _PATH.match(path)
    if match is None:
        return False
    value = msgspec.msgpack.decode(payload).get(match.group(1))
    index = match.group(2)
    if index is None:
        values = [value]
    elif index == "...":
        values = list(value.values()) if isinstance(value, dict) else []
    else:
        values = [value[int(index)]] if isinstance(value, list) and int(index) < len(value) else []
    return any(isinstance(x, float) and not math.isfinite(x) for x in values)
