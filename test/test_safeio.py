# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Bounded, strict reading (ncs_ltl/safeio.py), the resource limits and the abstraction gate's schema table.

The corpus (test_hostile.py) runs damaged files through the commands; these are the unit facts behind it.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ncs_ltl import limits, safeio
from ncs_ltl.abstraction import validate
from ncs_ltl.errors import AbstractionError, ResourceLimitError, ScenarioError


def yaml_(text: str):
    return safeio.parse_yaml(text, where="f", error=ScenarioError)


def json_(text: str):
    return safeio.parse_json(text, where="f", error=ScenarioError)


def test_yaml_is_read_with_the_1_2_core_schema():
    got = yaml_("a: 1\nb: 1e-3\nc: yes\nd: 010\ne: 0x1f\nf: .inf\ng: 2024-01-01\nh: 1:30\ni: ~\nj: true\nk: -.5\n"
                "l: 0o17\n")
    assert got == {"a": 1, "b": 0.001, "c": "yes", "d": 10, "e": 31, "f": math.inf, "g": "2024-01-01",
                   "h": "1:30", "i": None, "j": True, "k": -0.5, "l": 15}
    assert math.isnan(yaml_("x: .nan")["x"])


@pytest.mark.parametrize("text, needle", [
    ("a: 1\na: 2\n", "duplicate key 'a' (first at line 1)"),
    ("a: {b: 1, b: 2}", "duplicate key 'b'"),
    ("a: !!binary aGVsbG8=", "!!binary"),
    ("a: !!set {x, y}", "!!set"),
    ("a: !!timestamp 2001-12-14", "!!timestamp"),
    ("a: !!python/name:os.system", "!!python/name:os.system"),
    ("1: 2", "a key must be text"),
    ("[" * 40 + "]" * 40, "nested more than 32 levels deep"),
    ("a: &x [1, *x]", "a recursive alias"),
    ("a: 99999999999999999999999", "too large"),
    ("a: [1, 2", "not valid YAML at line 1"),
    ("a: b\x07", "not valid YAML"),
])
def test_yaml_refusals_are_one_line(text, needle):
    with pytest.raises(ScenarioError, match=None) as info:
        yaml_(text)
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_a_billion_laughs_is_refused_before_it_expands():
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 9)]
    with pytest.raises(ScenarioError, match="expands"):
        yaml_("\n".join(lines))
    assert yaml_("r: &r [1, 2]\ns: [*r, *r]") == {"r": [1, 2], "s": [[1, 2], [1, 2]]}  # a few aliases are fine


@pytest.mark.parametrize("text, needle", [
    ('{"a": NaN}', "NaN"), ('{"a": -Infinity}', "Infinity"), ('{"a": 1e999}', "overflows"),
    ('{"a": 1, "a": 2}', "duplicate key 'a'"), ("[" * 40 + "]" * 40, "deep"), ("[" * 10**5 + "]" * 10**5, "deep"),
    ("1" * 30, "too large"), ('{"a": ', "not JSON (line 1"),
])
def test_json_refusals_are_one_line(text, needle):
    with pytest.raises(ScenarioError) as info:
        json_(text)
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_json_depth_skips_brackets_inside_strings():
    assert json_('{"a": "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[", "b": "\\"[[["}') == {
        "a": "[" * 46, "b": '"[[['}
    assert json_("[1e308, -2.5e-300, 7]") == [1e308, -2.5e-300, 7]


def test_files_must_be_small_regular_utf8(tmp_path):
    read = lambda p, limit=100: safeio.read_text(p, limit=limit, error=ScenarioError, what="scenario file")  # noqa
    (tmp_path / "ok.yaml").write_bytes("\ufeffname: caf\u00e9\n".encode())
    assert read(tmp_path / "ok.yaml") == "name: caf\u00e9\n"  # a UTF-8 BOM is dropped
    (tmp_path / "latin1.yaml").write_bytes("name: caf\u00e9\n".encode("latin-1"))
    (tmp_path / "utf16.yaml").write_bytes("name: x\n".encode("utf-16-le"))
    (tmp_path / "big.yaml").write_bytes(b"#" * 101)
    (tmp_path / "dir.yaml").mkdir()
    for name, needle in (("latin1.yaml", "not UTF-8"), ("utf16.yaml", "NUL"), ("big.yaml", "more than the 100 bytes"),
                         ("dir.yaml", "is a directory"), ("none.yaml", "no such scenario file")):
        with pytest.raises(ScenarioError, match=needle):
            read(tmp_path / name)
    with pytest.raises(ScenarioError, match="not a regular file"):
        read("/dev/zero")


def test_number_array_takes_numbers_only():
    np.testing.assert_array_equal(safeio.number_array([[1, 2.5], [3, 4]]), [[1, 2.5], [3, 4]])
    for bad, needle in (([1, "2"], "text"), ([True, 1.0], "true/false"), ([None], "null"), ([[1, 2], [3]], "ragged"),
                        ([float("nan")], "NaN"), ([1e10], "magnitude")):
        with pytest.raises(ValueError, match=needle):
            safeio.number_array(bad, max_abs=1e9)


def test_memory_is_checked_before_allocation():
    limits.require_memory("a small table", 1e6)
    with pytest.raises(ResourceLimitError, match="steps: 10000000000 steps: needs about .* GiB"):
        limits.require_memory("steps: 10000000000 steps", limits.simulation_bytes(10**10, 2, 2))


def test_the_schema_table_takes_a_new_field_in_one_line(paper_abstraction_path, monkeypatch):
    doc = json.loads(paper_abstraction_path.read_text())
    doc["transitions"][0]["samples"][0]["stay_margin"] = [0.5] * len(doc["transitions"][0]["samples"][0]["eps"])
    with pytest.raises(AbstractionError, match="stay_margin: unknown field"):
        validate.check_document(doc)
    monkeypatch.setitem(validate.SAMPLE, "stay_margin", validate.array("L+1", optional=True))
    validate.check_document(doc)  # the one line: the field is typed, shaped against L and checked finite
    doc["transitions"][0]["samples"][0]["stay_margin"].pop()
    with pytest.raises(AbstractionError, match=r"stay_margin: shape \(\d+,\) does not fit \(L\+1\)"):
        validate.check_document(doc)
