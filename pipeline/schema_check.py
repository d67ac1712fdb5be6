"""Check that a log's own message definitions carry the fields hexpath reads.

rosbags builds message classes from the schemas stored in the log, so a corrupted or foreign
schema for, say, ``tf2_msgs/msg/TFMessage`` deserialises into objects without ``header`` and the
decoders would fail with AttributeError far from the cause. :func:`schema_mismatch` compares a
log's definition with the ROS 2 standard one: every standard field must exist with the same kind
(base type, nested message, sequence / array of them), recursively. Extra fields are fine (ROS 1
headers carry ``seq``), so real logs of every supported format pass.
"""

from __future__ import annotations

from typing import Any

__all__ = ["schema_mismatch"]


def _kind(desc: Any) -> tuple[str, Any]:
    """(node kind name, detail) of a rosbags field description: BASE type name, NAME message
    type, or SEQUENCE / ARRAY of an element description."""
    node, detail = desc
    name = getattr(node, "name", str(node))
    if name == "BASE":
        return name, detail[0]
    return name, detail


def _mismatch(have: dict, want: dict, msgtype: str, have_type: str, seen: set[str]) -> str | None:
    if msgtype in seen:
        return None
    seen.add(msgtype)
    if have_type not in have:
        return f"{have_type} has no definition"
    fields = dict(have[have_type][1])
    for name, desc in want[msgtype][1]:
        if name not in fields:
            return f"{msgtype} has no field {name!r}"
        problem = _compare(have, want, desc, fields[name], f"{msgtype}.{name}", seen)
        if problem:
            return problem
    return None


def _compare(have: dict, want: dict, want_desc: Any, have_desc: Any, where: str, seen: set[str]) -> str | None:
    wk, wd = _kind(want_desc)
    hk, hd = _kind(have_desc)
    if wk != hk:
        return f"{where} is a {hk.lower()}, expected a {wk.lower()}"
    if wk == "BASE":
        return None if wd == hd else f"{where} is {hd}, expected {wd}"
    if wk == "NAME":
        return _mismatch(have, want, wd, hd, seen)
    # SEQUENCE / ARRAY: (element description, bound)
    return _compare(have, want, wd[0], hd[0], f"{where}[]", seen)


def schema_mismatch(log_fielddefs: dict, standard_fielddefs: dict, msgtype: str) -> str | None:
    """Why the log's definition of ``msgtype`` lacks what the standard one has, or None.

    Both arguments are rosbags ``Typestore.fielddefs`` mappings; a type unknown to the standard
    store is not checked.
    """
    if msgtype not in standard_fielddefs:
        return None
    return _mismatch(log_fielddefs, standard_fielddefs, msgtype, msgtype, set())
