"""sahrs.io.jsonconfig: JSON configuration files -> frozen dataclasses, every key checked."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import pytest

from sahrs.errors import CalibrationError, InputError
from sahrs.io.jsonconfig import MAX_LISTED_KEYS, dataclass_from_dict, read_json


@dataclass(frozen=True)
class Inner:
    noise: float = 1.0
    rate_hz: float | None = None

    def __post_init__(self):
        if self.noise < 0:
            raise ValueError("Inner.noise must be >= 0")


@dataclass(frozen=True)
class Outer:
    name: str = "x"
    count: int = 3
    on: bool = False
    inner: Inner = field(default_factory=Inner)


@dataclass(frozen=True)
class Required:
    kind: str
    start_s: float
    size: float | None = None


Wide = dataclass(frozen=True)(type("Wide", (), {"__annotations__": {f"gain_{k}": "float" for k in range(20)},
                                                 **{f"gain_{k}": 0.0 for k in range(20)}}))


def test_values_types_defaults_base_and_comments():
    o = dataclass_from_dict(Outer, {"_comment": "hi", "count": 5, "inner": {"noise": 2}}, "f.json")
    assert o == Outer(count=5, inner=Inner(noise=2.0)) and isinstance(o.inner.noise, float)
    base = Outer(name="base", inner=Inner(rate_hz=10.0))
    o = dataclass_from_dict(Outer, {"inner": {"noise": 0.5}}, "f.json", base=base)
    assert o.name == "base" and o.inner == Inner(noise=0.5, rate_hz=10.0)  # nested keys keep the base's others
    assert dataclass_from_dict(Outer, {"inner": {"rate_hz": None}}, "f.json").inner.rate_hz is None


@pytest.mark.parametrize("doc, message", [
    ({"cuont": 1}, "f.json: unknown key 'cuont'; known keys: name, count, on, inner"),
    ({"inner": {"nois": 1}}, "f.json: unknown key 'inner.nois'; known keys of 'inner': noise, rate_hz"),
    ({"count": 3.0}, "f.json: 'count': must be an integer, got 3.0"),
    ({"count": True}, "'count': must be an integer"),
    ({"on": 1}, "'on': must be true or false, got 1"),
    ({"name": 3}, "'name': must be text"),
    ({"inner": {"noise": "high"}}, "f.json: 'inner.noise': must be a number, got 'high'"),
    ({"inner": {"noise": float("nan")}}, "'inner.noise': must be a number, got nan"),
    ({"inner": {"noise": None}}, "'inner.noise': must not be null"),
    ({"inner": {"noise": -1}}, "f.json: Inner.noise must be >= 0"),
    ({"inner": [1]}, "f.json: 'inner' must be a JSON object"),
    ([1, 2], "f.json must be a JSON object"),
])
def test_errors_name_the_key(doc, message):
    with pytest.raises(InputError) as err:
        dataclass_from_dict(Outer, doc, "f.json")
    assert message in str(err.value)


def test_required_keys_and_many_fields():
    assert dataclass_from_dict(Required, {"kind": "step", "start_s": 1}, "f").start_s == 1.0
    with pytest.raises(InputError, match="f: missing key 'start_s'"):
        dataclass_from_dict(Required, {"kind": "step"}, "f")
    assert len(Wide.__dataclass_fields__) > MAX_LISTED_KEYS
    with pytest.raises(InputError, match=r"unknown key 'gain_1x' \(did you mean 'gain_1'"):
        dataclass_from_dict(Wide, {"gain_1x": 1.0}, "f")


def test_read_json(tmp_path):
    p = tmp_path / "c.json"
    p.write_text(json.dumps({"a": 1}))
    assert read_json(p, "config") == {"a": 1}
    with pytest.raises(InputError, match="config .*none.json: no such file"):
        read_json(tmp_path / "none.json", "config")
    with pytest.raises(InputError, match="is a folder, not a file"):
        read_json(tmp_path, "config")
    p.write_text("{\n  'a': 1}")
    with pytest.raises(InputError, match=r"config .*c.json: not valid JSON \(line 2, column 3: "):
        read_json(p, "config")
    with pytest.raises(CalibrationError, match="not valid JSON"):
        read_json(p, "calibration file", invalid=CalibrationError)
    p.write_bytes(b'{"a": "\xff"}')
    with pytest.raises(InputError, match="not UTF-8 text"):
        read_json(p, "config")
