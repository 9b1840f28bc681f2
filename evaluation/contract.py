"""The recognition contract: what a recogniser returns for one scan, in Python and as JSON.

The JSON form is the record `doorkit recognize --json` prints, one object per scan per line,
and what `doorkit evaluate --predictions` reads; its JSON Schema ships in the package
(toolkit/data/recognition.schema.json, `SCHEMA_FILE`) and every record read is checked against it.
The Python form is `Recognition` (toolkit.recognition.records, the pipeline's own result type,
re-exported here), which a plug-in recogniser (evaluation.recognizer) returns for a `ScanInput`.
Coordinates are metres in the record's `frame`, the camera optical frame of the scan (x right, y
down, z forward) unless the frame says otherwise; None / null where a value is unknown.
"""
from __future__ import annotations

import functools
import json
import math
from typing import Any

import fastjsonschema
from jsonschema import Draft202012Validator
from jsonschema.exceptions import best_match

from toolkit.config import package_file
from toolkit.recognition.fields import DIRECTION_FIELDS, POINT_FIELDS
from toolkit.recognition.records import CAMERA_FRAME, Recognition, ScanInput

__all__ = ["CAMERA_FRAME", "POINT_KEYS", "SCHEMA_FILE", "Recognition", "ScanInput", "parse_record",
           "conforms", "record_problem", "validator"]

SCHEMA_FILE = package_file("recognition.schema.json")
# Keys of a record that are (3,) points or directions, in the record's frame.
POINT_KEYS = POINT_FIELDS + DIRECTION_FIELDS


@functools.lru_cache(maxsize=1)
def _schema() -> dict:
    schema = json.loads(SCHEMA_FILE.read_text())
    Draft202012Validator.check_schema(schema)
    return schema


@functools.lru_cache(maxsize=1)
def validator() -> Draft202012Validator:
    """The validator of the shipped schema (read once per process): the authority on the contract."""
    return Draft202012Validator(_schema())


@functools.lru_cache(maxsize=1)
def _conforms():
    """The shipped schema compiled to Python once per process (fastjsonschema, ~50x faster than
    the validator on a conforming record); a verdict only, no message. It reads the schema with
    draft-07 semantics, which agree with 2020-12 on every keyword this schema uses (type, enum,
    const, not, anyOf, $ref into $defs with no sibling keywords, if/then, properties,
    additionalProperties, required, minItems/maxItems, minLength/maxLength, minimum/maximum);
    tests/test_contract_validation.py checks that both give the same verdict on a record that
    breaks each of them and on seeded random mutations of conforming records."""
    return fastjsonschema.compile(_schema(), use_default=False, use_formats=False)


def conforms(record: Any) -> bool:
    """Whether record conforms to the contract, by the compiled schema; False also when the compiled
    check cannot decide (it raised something other than its verdict), so the caller asks the
    validator."""
    try:
        _conforms()(record)
    except Exception:  # a JsonSchemaException or anything the generated code trips on
        return False
    return True


def record_problem(record: Any) -> str | None:
    """One line saying how record departs from the contract (the most relevant violation, with
    where in the record), or None when it conforms. A record the compiled schema accepts is not
    checked again; any other goes to the validator, whose verdict and message stand."""
    if conforms(record):
        return None
    errors = sorted(validator().iter_errors(record), key=lambda e: (len(e.absolute_path), e.message))
    if not errors:
        return None
    e = best_match(errors)
    where = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in e.absolute_path).lstrip(".")
    msg = e.message if len(e.message) <= 160 else e.message[:157] + "..."
    return f"{where}: {msg}" if where else msg


def _reject_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def _finite_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise ValueError(f"{text} is out of the range of a float")
    return v


# Built once: json.loads with these hooks builds a decoder per call, a third of a record's parsing.
_DECODER = json.JSONDecoder(parse_constant=_reject_constant, parse_float=_finite_float)


def parse_record(line: str) -> Any:
    """The JSON value of one line; ValueError for text that is not strict JSON (NaN, Infinity and
    numbers beyond a float are refused: the contract has null for an unknown value)."""
    if line.startswith("\ufeff"):  # json.loads' own message for a byte-order mark
        return json.loads(line, parse_constant=_reject_constant, parse_float=_finite_float)
    return _DECODER.decode(line)
