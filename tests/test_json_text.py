"""result.json's text (graphcal.io.json_text.dumps_indented) is json.dumps's, character for character (issue 17)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from graphcal.io.json_text import dumps_indented


def _dumps(document, indent=1):
    return json.dumps(document, indent=indent, allow_nan=False, ensure_ascii=False)


def test_a_calibration_result_document_is_written_as_json_dumps_writes_it():
    import graphcal
    from graphcal.io.results import result_document
    from graphcal.synthetic import make_scene

    problem = make_scene("moving", num_images=8, seed=3).problem
    document = result_document(graphcal.calibrate(problem), base_H_tool=problem.base_H_tool)
    assert len(_dumps(document)) > 10_000
    assert dumps_indented(document) == _dumps(document)
    assert dumps_indented(document, indent=2) == _dumps(document, indent=2)


ODD = [
    {"a": [1.0, 2, True, None, 'é\n"\u2028', [], {}, (1.5, 2.5)], "b": {"c": np.float64(0.1), "d": [np.float64(3.0)]}},
    {"big": 1e300, "zero": -0.0, "tiny": 5e-324, "int": 10**30, "neg": -7},
    [[[]]],
    {},
    [],
    "text",
    1.5,
    3,
    None,
    True,
    {"k": (1, (2, [3.25, -1e-12]))},
    [float(x) for x in np.random.default_rng(0).normal(size=50)],
]


@pytest.mark.parametrize("document", ODD, ids=range(len(ODD)))
def test_every_json_value_is_written_alike(document):
    assert dumps_indented(document) == _dumps(document)


BAD = [{"x": float("nan")}, [float("inf")], [1.0, float("-inf")], {1: 2}, {None: 1}, {"a": np.int64(3)}, {"s": {1, 2}}]


@pytest.mark.parametrize("document", BAD, ids=range(len(BAD)))
def test_what_json_refuses_or_spells_its_own_way_is_json_dumps_own(document):
    try:
        expected = _dumps(document)
    except (TypeError, ValueError) as exc:
        with pytest.raises(type(exc), match=str(exc)):
            dumps_indented(document)
    else:
        assert dumps_indented(document) == expected


def test_a_circular_document_is_refused_as_json_refuses_it():
    loop: list = []
    loop.append(loop)
    with pytest.raises(ValueError, match="Circular reference"):
        dumps_indented(loop)
