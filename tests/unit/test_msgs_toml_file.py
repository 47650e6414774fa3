"""msgs.toml_file: a TOML file decoded strictly into a struct, with a refusal naming file, table and key."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
import pytest

from msgs.errors import GloveboxError
from msgs.toml_file import convert_toml_data, decode_toml_file


class Port(msgspec.Struct, forbid_unknown_fields=True):
    key: str


class Unit(msgspec.Struct, forbid_unknown_fields=True, kw_only=True):
    kind: Literal["arm", "hand"]
    speed: Annotated[float, msgspec.Meta(gt=0)] = 1.0
    ports: dict[str, Port] = {}
    size: tuple[float, float] = (0.0, 0.0)


class Plant(msgspec.Struct, forbid_unknown_fields=True):
    units: dict[str, Unit] = {}
    rows: list[Unit] = []
    count: int = 0


class RowError(GloveboxError):
    """The error class a caller asks for."""


def _refusal(data: dict) -> str:
    with pytest.raises(GloveboxError) as refused:
        convert_toml_data(data, Plant, where="f.toml")
    return str(refused.value)


def test_a_valid_document_decodes_with_defaults():
    plant = convert_toml_data({"units": {"a": {"kind": "arm", "ports": {"p": {"key": "x/y"}}}}, "count": 3}, Plant,
                              where="f.toml")
    assert plant.units["a"] == Unit(kind="arm", ports={"p": Port("x/y")}) and plant.count == 3 and plant.rows == []


def test_the_failing_entry_of_a_map_is_named_not_the_first():
    data = {"units": {"ok": {"kind": "arm"}, "bad.one": {"kind": "arm", "sped": 2.0}}}
    assert _refusal(data) == ("f.toml: [units.\"bad.one\"] has no key 'sped' (known: kind, speed, ports, size); "
                              "did you mean 'speed'?")


def test_nested_tables_values_and_array_entries_are_named_in_toml_words():
    assert _refusal({"units": {"a": {"kind": "arm", "ports": {"p": {"key": 3}}}}}) == (
        "f.toml: [units.a.ports.p] key: expected a string, got int 3")
    assert _refusal({"rows": [{"kind": "arm"}, {"kind": "arm", "size": [1.0, "2"]}]}) == (
        'f.toml: [[rows]] #2 size[1]: expected a number, got str "2"')
    assert _refusal({"rows": [{"kind": "arm", "size": [1.0]}]}) == (
        "f.toml: [[rows]] #1 size: expected an array of length 2, got array [1.0]")
    assert _refusal({"rows": [{"speed": 1.0}]}) == "f.toml: [[rows]] #1 needs the key 'kind'"


def test_no_coercion_and_bounds_and_choices_are_said():
    assert _refusal({"count": "3"}) == 'f.toml: count: expected an integer, got str "3"'
    assert _refusal({"count": True}) == "f.toml: count: expected an integer, got bool true"
    assert _refusal({"count": 3.0}) == "f.toml: count: expected an integer, got float 3.0"
    assert _refusal({"units": {"a": {"kind": "arm", "speed": 0.0}}}) == (
        "f.toml: [units.a] speed: expected a number > 0.0, got float 0.0")
    assert _refusal({"units": {"a": {"kind": "harm"}}}) == (
        "f.toml: [units.a] kind 'harm' is not one of 'arm', 'hand'; did you mean 'arm'?")
    assert _refusal({"units": {"a": {"kind": "wheel"}}}) == "f.toml: [units.a] kind 'wheel' is not one of 'arm', 'hand'"
    assert _refusal({"zzz": 1}) == "f.toml: the top level has no key 'zzz' (known: units, rows, count)"


def test_file_problems_are_said_with_the_file_and_the_callers_error_class(tmp_path):
    path = tmp_path / "plant.toml"
    with pytest.raises(RowError, match=f"^plant file {path} does not exist$"):
        decode_toml_file(path, Plant, what="plant file", error=RowError)
    path.write_text("[units\n")
    with pytest.raises(RowError, match=f"^plant file {path}: not valid TOML: "):
        decode_toml_file(path, Plant, what="plant file", error=RowError)
    path.write_bytes(b"count = 1 # \xff\n")
    with pytest.raises(RowError, match="not UTF-8 text"):
        decode_toml_file(path, Plant, what="plant file", error=RowError)
    path.write_text('[units.a]\nkind = "hand"\n')
    assert decode_toml_file(path, Plant).units["a"].kind == "hand"
    path.write_text("count = 1\n[units.a]\nkind = 4\n")
    with pytest.raises(RowError, match=f"^{path}: \\[units.a\\] kind: expected a string, got int 4$"):
        decode_toml_file(path, Plant, error=RowError)
