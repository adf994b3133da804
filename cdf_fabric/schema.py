"""Declarative msgpack schemas with strict validation.

A message class lists its payload fields as `FieldSpec`s.  `encode` turns an
instance into a msgpack map; `decode` turns bytes back into an instance and
raises `MessageError` (never anything else) when the bytes are not msgpack,
not a map, of another schema version, or when any field has the wrong type,
length, a non-finite number or a value out of range.

Every payload carries the same header:
  v       schema version (int)
  seq     per-publisher sequence number (int, starts at 0)
  src_ns  wall-clock time (ns) of the measurement this message derives from,
          copied unchanged through every hop so latency can be measured end to end
  pub_ns  wall-clock time (ns) at which this hop published it
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

import msgpack

from .errors import MessageError

UINT64_MAX = 2**64 - 1
INT64_MAX = 2**63 - 1
MAX_STR = 256
MAX_ARRAY = 64
MAX_MAP = 128
MAX_PAYLOAD = 64 * 1024

# Field kinds: scalar kinds and their array forms ("float[]" ...), plus a map.
SCALAR_KINDS = ("float", "int", "bool", "str")
KINDS = SCALAR_KINDS + tuple(k + "[]" for k in SCALAR_KINDS) + ("map[str,int]", "map[str,float]")


@dataclass(frozen=True)
class FieldSpec:
    """One payload field: name, kind, unit, valid range and allowed lengths.

    `length` is an exact length, a tuple of allowed lengths, or None for any
    length up to MAX_ARRAY.  `same_length_as` ties an array's length to
    another array field of the same message.  `choices` restricts a string.
    """

    name: str
    kind: str
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    length: int | tuple[int, ...] | None = None
    same_length_as: str | None = None
    choices: tuple[str, ...] | None = None
    doc: str = ""

    is_array: bool = field(init=False, repr=False, compare=False)
    is_map: bool = field(init=False, repr=False, compare=False)
    scalar_kind: str = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown field kind {self.kind!r}")
        # derived once: these are read for every field of every message
        object.__setattr__(self, "is_array", self.kind.endswith("[]"))
        object.__setattr__(self, "is_map", self.kind.startswith("map"))
        object.__setattr__(self, "scalar_kind", self.kind[:-2] if self.is_array else self.kind)

    def range_text(self) -> str:
        """Human-readable range, as written in keyexprs.md."""
        if self.choices:
            return " \\| ".join(self.choices)
        if self.lo is None and self.hi is None:
            return "-"
        lo = "-inf" if self.lo is None else _fmt(self.lo)
        hi = "inf" if self.hi is None else _fmt(self.hi)
        return f"{lo} .. {hi}"

    def length_text(self) -> str:
        if not self.is_array:
            return "-"
        if self.same_length_as:
            return f"= {self.same_length_as}"
        if self.length is None:
            return f"0..{MAX_ARRAY}"
        if isinstance(self.length, tuple):
            return " \\| ".join(str(n) for n in self.length)
        return str(self.length)


def _fmt(x: float) -> str:
    if isinstance(x, int):
        return str(x)
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


HEADER_FIELDS: tuple[FieldSpec, ...] = (
    FieldSpec("v", "int", lo=0, hi=65535, doc="schema version"),
    FieldSpec("seq", "int", lo=0, hi=UINT64_MAX, doc="per-publisher sequence number"),
    FieldSpec("src_ns", "int", "ns", lo=0, hi=INT64_MAX, doc="source sample time (wall clock), carried through hops"),
    FieldSpec("pub_ns", "int", "ns", lo=0, hi=INT64_MAX, doc="time this hop published (wall clock)"),
)
HEADER_NAMES = tuple(f.name for f in HEADER_FIELDS)


@dataclass(kw_only=True)
class Message:
    """Base of every wire message.

    Declare a message with the `message` decorator and one `wire(...)` field
    per payload field; the header (seq, src_ns, pub_ns) is inherited and filled
    by the publisher.  Override `check` for cross-field rules (for example a
    unit quaternion).
    """

    SCHEMA: ClassVar[str] = ""
    VERSION: ClassVar[int] = 0
    FIELDS: ClassVar[tuple[FieldSpec, ...]] = ()

    seq: int = 0
    src_ns: int = 0
    pub_ns: int = 0

    def check(self) -> None:
        """Cross-field validation hook; raise MessageError on failure."""

    def to_dict(self) -> dict[str, Any]:
        """The payload as a plain dict (header included), as it goes on the wire."""
        out: dict[str, Any] = {"v": self.VERSION, "seq": self.seq, "src_ns": self.src_ns, "pub_ns": self.pub_ns}
        for spec in self.FIELDS:
            value = getattr(self, spec.name)
            if spec.is_array:
                value = value.tolist() if hasattr(value, "tolist") else list(value)
                if not {type(x) for x in value} <= _PLAIN_TYPES:
                    value = [_plain(x) for x in value]
            elif spec.is_map:
                value = {str(k): _plain(v) for k, v in value.items()}
            else:
                value = _plain(value)
            out[spec.name] = value
        return out

    def encode(self) -> bytes:
        """Validate, then pack as msgpack. Raises MessageError on invalid content."""
        data = self.to_dict()
        validate_dict(type(self), data)
        self.check()
        return msgpack.packb(data, use_bin_type=True)


def wire(kind: str, unit: str = "", doc: str = "", **limits: Any) -> Any:
    """A payload field of a message: its kind, unit, description and limits (see FieldSpec)."""
    return field(metadata={"wire": dict(kind=kind, unit=unit, doc=doc, **limits)})


def message(schema: str, version: int):
    """Class decorator: make a kw-only dataclass and collect its wire fields as FIELDS."""

    def wrap(cls: type) -> type:
        cls = dataclass(kw_only=True)(cls)
        cls.SCHEMA = schema
        cls.VERSION = version
        cls.FIELDS = tuple(
            FieldSpec(f.name, **f.metadata["wire"]) for f in fields(cls) if "wire" in f.metadata
        )
        return cls

    return wrap


_PLAIN_TYPES = frozenset((int, float, str, bool))


def _plain(x: Any) -> Any:
    """numpy scalars -> builtins, so msgpack packs them."""
    if hasattr(x, "item") and not isinstance(x, (str, bytes)):
        return x.item()
    return x


def _check_scalar(spec: FieldSpec, kind: str, value: Any, where: str) -> None:
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (float, int)):
            raise MessageError("type", f"{where} must be a number, got {type(value).__name__}")
        if not math.isfinite(value):
            raise MessageError("non_finite", f"{where} is {value}")
    elif kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise MessageError("type", f"{where} must be an int, got {type(value).__name__}")
    elif kind == "bool":
        if not isinstance(value, bool):
            raise MessageError("type", f"{where} must be a bool, got {type(value).__name__}")
        return
    elif kind == "str":
        if not isinstance(value, str):
            raise MessageError("type", f"{where} must be a string, got {type(value).__name__}")
        if len(value) > MAX_STR:
            raise MessageError("length", f"{where} is longer than {MAX_STR} characters")
        if spec.choices is not None and value not in spec.choices:
            raise MessageError("range", f"{where}={value!r} is not one of {spec.choices}")
        return
    if spec.lo is not None and value < spec.lo:
        raise MessageError("range", f"{where}={value} is below {spec.lo}")
    if spec.hi is not None and value > spec.hi:
        raise MessageError("range", f"{where}={value} is above {spec.hi}")


_FLOAT_TYPES = frozenset((float, int))
_INT_TYPES = frozenset((int,))


def _fast_numeric_ok(spec: FieldSpec, kind: str, value: list | tuple) -> bool:
    """Whole-array check of a numeric array; False means "check item by item" (to name the culprit)."""
    if kind == "float":
        if not {type(x) for x in value} <= _FLOAT_TYPES or not math.isfinite(sum(value)):
            return False
    elif kind == "int":
        if not {type(x) for x in value} <= _INT_TYPES:
            return False
    else:
        return False
    return (spec.lo is None or min(value) >= spec.lo) and (spec.hi is None or max(value) <= spec.hi)


def _check_field(spec: FieldSpec, value: Any, data: dict[str, Any]) -> None:
    if spec.is_array:
        if not isinstance(value, (list, tuple)):
            raise MessageError("type", f"{spec.name} must be an array, got {type(value).__name__}")
        n = len(value)
        if spec.same_length_as is not None:
            other = data.get(spec.same_length_as)
            if isinstance(other, (list, tuple)) and n != len(other):
                raise MessageError("length", f"{spec.name} has {n} items, {spec.same_length_as} has {len(other)}")
        elif isinstance(spec.length, int) and n != spec.length:
            raise MessageError("length", f"{spec.name} has {n} items, expected {spec.length}")
        elif isinstance(spec.length, tuple) and n not in spec.length:
            raise MessageError("length", f"{spec.name} has {n} items, expected one of {spec.length}")
        if n > MAX_ARRAY:
            raise MessageError("length", f"{spec.name} has {n} items, more than {MAX_ARRAY}")
        kind = spec.scalar_kind
        if n and _fast_numeric_ok(spec, kind, value):
            return
        for i, item in enumerate(value):
            _check_scalar(spec, kind, item, f"{spec.name}[{i}]")
    elif spec.is_map:
        if not isinstance(value, dict):
            raise MessageError("type", f"{spec.name} must be a map, got {type(value).__name__}")
        if len(value) > MAX_MAP:
            raise MessageError("length", f"{spec.name} has more than {MAX_MAP} entries")
        kind = "int" if spec.kind == "map[str,int]" else "float"
        for k, v in value.items():
            if not isinstance(k, str) or len(k) > MAX_STR:
                raise MessageError("type", f"{spec.name} keys must be short strings")
            _check_scalar(spec, kind, v, f"{spec.name}[{k!r}]")
    else:
        _check_scalar(spec, spec.kind, value, spec.name)


_EXPECTED_KEYS: dict[type, frozenset[str]] = {}


def _expected_keys(cls: type[Message]) -> frozenset[str]:
    keys = _EXPECTED_KEYS.get(cls)
    if keys is None:
        keys = _EXPECTED_KEYS[cls] = frozenset(HEADER_NAMES) | {f.name for f in cls.FIELDS}
    return keys


def validate_dict(cls: type[Message], data: Any) -> None:
    """Validate a decoded payload dict against `cls`; raise MessageError."""
    if not isinstance(data, dict):
        raise MessageError("not_a_map", f"payload is a {type(data).__name__}, expected a map")
    version = data.get("v")
    if version != cls.VERSION or isinstance(version, bool):
        raise MessageError("version", f"{cls.SCHEMA} version {version!r}, this build speaks {cls.VERSION}")
    expected = _expected_keys(cls)
    if data.keys() != expected:
        missing = expected - data.keys()
        if missing:
            raise MessageError("missing_field", f"{cls.SCHEMA} lacks {sorted(missing)}")
        unknown = data.keys() - expected
        raise MessageError("unknown_field", f"{cls.SCHEMA} has unexpected {sorted(map(str, unknown))}")
    for spec in HEADER_FIELDS[1:]:
        value = data[spec.name]
        if type(value) is not int or not 0 <= value <= spec.hi:   # fast path; the checker names the problem
            _check_field(spec, value, data)
    for spec in cls.FIELDS:
        _check_field(spec, data[spec.name], data)


def decode(cls: type[Message], payload: bytes) -> Message:
    """Decode and validate msgpack `payload` as a `cls` message; raise MessageError."""
    if len(payload) > MAX_PAYLOAD:
        raise MessageError("too_large", f"{len(payload)} bytes, more than {MAX_PAYLOAD}")
    try:
        data = msgpack.unpackb(payload, raw=False, strict_map_key=True, use_list=True)
    except Exception as exc:  # msgpack raises several unrelated types on garbage
        raise MessageError("malformed", f"not msgpack: {exc.__class__.__name__}: {exc}") from exc
    validate_dict(cls, data)
    kwargs = {f.name: data[f.name] for f in fields(cls)}  # type: ignore[arg-type]
    msg = cls(**kwargs)
    msg.check()
    return msg
