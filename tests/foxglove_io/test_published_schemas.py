"""The well-known messages of the demo's ``run.mcap`` against Foxglove's published
schemas (``foxglove-schemas-protobuf``, the protobuf classes Foxglove publishes), not
against the schemas the file carries: the file's schema of every ``foxglove.*`` message
has the published fields (names, numbers, types, labels), and every payload parses into
the published message, from its bytes with no field left unknown and from its JSON form
strictly (``json_format.ParseDict`` without ``ignore_unknown_fields``)."""

from __future__ import annotations

import importlib
from collections import defaultdict
from pathlib import Path
from typing import Any

import foxglove_schemas_protobuf as published
import pytest
from google.protobuf import descriptor_pb2, json_format, message_factory
from google.protobuf.descriptor_pool import DescriptorPool
from google.protobuf.unknown_fields import UnknownFieldSet
from mcap.reader import make_reader

from firmware_py.foxglove import topics as tp
from firmware_py.foxglove.convert import WELL_KNOWN


def _published(full_name: str) -> Any:
    """The published class of ``foxglove.<Name>`` (``foxglove_schemas_protobuf.<Name>_pb2``:
    every foxglove message, nested ones too, has a module of its own)."""
    package, name = full_name.split(".")
    assert package == "foxglove", full_name
    return getattr(importlib.import_module(f"{published.__name__}.{name}_pb2"), name)


def _field_table(descriptor: Any) -> dict[str, tuple[Any, ...]]:
    """name -> (number, type, repeated, type name of a message or enum field, an enum's
    values)."""
    out = {}
    for f in descriptor.fields:
        kind = f.message_type or f.enum_type
        values = tuple((v.name, v.number) for v in f.enum_type.values) if f.enum_type else ()
        out[f.name] = (f.number, f.type, f.is_repeated,
                       kind.full_name if kind is not None else "", values)
    return out


def _file_classes(schema_data: bytes) -> tuple[DescriptorPool, dict[str, Any]]:
    """The file's own schema (a FileDescriptorSet) in a pool of its own, and the class of
    every message it defines, by full name."""
    pool = DescriptorPool()
    files = descriptor_pb2.FileDescriptorSet.FromString(schema_data).file
    pending = {fd.name: fd for fd in files}

    def add(fd: descriptor_pb2.FileDescriptorProto) -> None:
        for dep in fd.dependency:
            if dep in pending:
                add(pending.pop(dep))
        pool.Add(fd)

    while pending:
        add(pending.popitem()[1])
    classes = {}
    for fd in files:
        for msg in pool.FindFileByName(fd.name).message_types_by_name.values():
            stack = [msg]
            while stack:
                d = stack.pop()
                classes[d.full_name] = message_factory.GetMessageClass(d)
                stack.extend(d.nested_types)
    return pool, classes


def _no_unknown_fields(message: Any, path: str = "") -> None:
    assert len(UnknownFieldSet(message)) == 0, f"unknown fields in {path or 'the message'}"
    for field, value in message.ListFields():
        if field.message_type is None or field.message_type.GetOptions().map_entry:
            continue
        for k, item in enumerate(value if field.is_repeated else [value]):
            _no_unknown_fields(item, f"{path}.{field.name}[{k}]")


@pytest.fixture(scope="module")
def well_known(demo_run: tuple[Path, dict[str, Any]]) -> dict[str, Any]:
    """topic -> (schema name, schema data, payloads) of every protobuf channel."""
    out: dict[str, Any] = {}
    payloads: defaultdict[str, list[bytes]] = defaultdict(list)
    with (demo_run[0] / "run.mcap").open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.message_encoding != "protobuf":
                continue
            out.setdefault(channel.topic, (schema.name, schema.data))
            payloads[channel.topic].append(message.data)
    return {topic: (*out[topic], payloads[topic]) for topic in out}


def test_every_well_known_topic_is_in_the_run_with_its_published_schema_name(well_known
                                                                            ) -> None:
    assert set(well_known) == set(WELL_KNOWN)
    for topic, (name, _data, payloads) in well_known.items():
        assert name == WELL_KNOWN[topic] == _published(name).DESCRIPTOR.full_name
        assert payloads, topic


def test_the_files_schemas_have_the_published_fields(well_known) -> None:
    compared = set()
    for _topic, (_name, data, _payloads) in well_known.items():
        _pool, classes = _file_classes(data)
        for full_name, cls in classes.items():
            if not full_name.startswith("foxglove."):
                continue
            ours = _field_table(cls.DESCRIPTOR)
            theirs = _field_table(_published(full_name).DESCRIPTOR)
            assert ours == theirs, full_name
            compared.add(full_name)
    # the nested messages the scene and transforms use were compared too
    assert {"foxglove.Log", "foxglove.FrameTransform", "foxglove.SceneUpdate",
            "foxglove.SceneEntity", "foxglove.SpherePrimitive", "foxglove.LinePrimitive",
            "foxglove.CylinderPrimitive", "foxglove.Pose", "foxglove.Vector3",
            "foxglove.Quaternion", "foxglove.Color", "foxglove.Point3"} <= compared


def test_every_payload_parses_into_the_published_message_strictly(well_known) -> None:
    counts = {}
    for topic, (name, data, payloads) in well_known.items():
        cls = _published(name)
        _pool, classes = _file_classes(data)
        own = classes[name]
        for k, payload in enumerate(payloads):
            theirs = cls.FromString(payload)
            _no_unknown_fields(theirs, f"{topic}[{k}]")
            as_json = json_format.MessageToDict(own.FromString(payload),
                                                preserving_proto_field_name=True)
            strict = json_format.ParseDict(as_json, cls())          # unknown names fail
            assert strict == theirs, f"{topic}[{k}]"
            assert theirs.SerializeToString(deterministic=True) == strict.SerializeToString(
                deterministic=True)
        counts[topic] = len(payloads)
    assert counts[tp.TF] >= 400 and counts[tp.LOG] >= 3 and counts[tp.FIXES] >= 1, counts


def test_a_wrong_field_or_type_fails_the_strict_parse() -> None:
    """The check above can fail: the strict parse refuses what the published schema does
    not have."""
    log = _published("foxglove.Log")
    with pytest.raises(json_format.ParseError):
        json_format.ParseDict({"message": "x", "severity": 2}, log())
    with pytest.raises(json_format.ParseError):
        json_format.ParseDict({"message": "x", "line": "not a number"}, log())
    transform = _published("foxglove.FrameTransform")
    with pytest.raises(json_format.ParseError):
        json_format.ParseDict({"translation": {"x": 1.0, "w": 0.0}}, transform())
    # a payload with a field number the published message lacks is caught as unknown
    extra = transform(parent_frame_id="world").SerializeToString() + bytes([0xF8, 0x01, 0x01])
    with pytest.raises(AssertionError):
        _no_unknown_fields(transform.FromString(extra))
