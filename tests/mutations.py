"""Hypothesis strategies that mutate valid inputs for the property tests of issue 21: a JSON document's
values replaced, keys removed or added, list elements repeated, its text spliced; a file's bytes spliced
or cut short."""

from __future__ import annotations

import copy
import json
from typing import Any

from hypothesis import strategies as st

JSON_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-3, 40)
    | st.integers(-(10**30), 10**30)
    | st.sampled_from([2**31, 2**63, -1])
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
    | st.sampled_from(
        ["one-leaf", "sub-class", "knn", "tree", "none", "log", "point", "close", "far", "pointcog-objects-memory", "pointcog-dataset"]
    ),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)


def json_paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key/index path into ``doc``, the root included."""
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += json_paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += json_paths(v, prefix + (i,))
    return out


def _at(doc: Any, path: tuple) -> Any:
    for k in path:
        doc = doc[k]
    return doc


@st.composite
def mutated_json(draw: Any, base: Any) -> str:
    """``base`` with 1-4 edits (a value replaced, a key or element removed, an element repeated, a key added),
    as text; half the time that text is also spliced (a slice replaced by a few random characters)."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 4))):
        paths = json_paths(doc)
        path = draw(st.sampled_from(paths[1:] or paths))
        if not path:
            doc = draw(JSON_VALUES)
            break
        parent, key = _at(doc, path[:-1]), path[-1]
        op = draw(st.sampled_from(["replace", "remove", "repeat", "add"]))
        if op == "replace":
            parent[key] = draw(JSON_VALUES)
        elif op == "remove":
            del parent[key]
        elif op == "repeat" and isinstance(parent, list):
            parent.insert(key, copy.deepcopy(parent[key]))
        elif isinstance(parent, dict):
            parent[draw(st.text(max_size=8))] = draw(JSON_VALUES)
        if not isinstance(doc, (dict, list)):
            break
    text = json.dumps(doc, indent=1)
    if draw(st.booleans()):
        return text
    i = draw(st.integers(0, len(text)))
    j = min(len(text), i + draw(st.integers(0, 40)))
    return text[:i] + draw(st.text(max_size=6)) + text[j:]


@st.composite
def mutated_bytes(draw: Any, base: bytes) -> bytes:
    """``base`` with 1-3 slices replaced by random bytes, or cut short."""
    data = base
    if draw(st.integers(0, 3)) == 0:
        return data[: draw(st.integers(0, len(data)))]
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(data)))
        j = min(len(data), i + draw(st.integers(0, 64)))
        data = data[:i] + draw(st.binary(max_size=16)) + data[j:]
    return data
