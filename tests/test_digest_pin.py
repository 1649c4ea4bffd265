"""The smoke digest's pin rule (studies/reproduction/digest.py): exact on a measured kind of
machine, outcomes only on a kind never measured."""

import json

from studies.reproduction.digest import OUTCOME_STAGES, machine_kind, unmeasured_digest

HERE = {"cpu": "AMD EPYC", "blas": "openblas:Haswell", "numpy_simd": "AVX2", "torch": "AVX2"}
ELSEWHERE = {"cpu": "Intel Xeon", "blas": "openblas:SkylakeX", "numpy_simd": "AVX512_SKX", "torch": "AVX512"}
PINNED = {"collect": "c0", "collect_labels": "labels0", "table1": "t1", "table2": "t2"}


def _golden(tmp_path, *entries):
    path = tmp_path / "pin.json"
    path.write_text(json.dumps({"measured": [{"machine": name, "kind": kind, "digest": digest}
                                             for name, kind, digest in entries]}))
    return path


def test_a_measured_kind_must_give_its_digest_exactly(tmp_path):
    golden = _golden(tmp_path, ("here", HERE, PINNED))
    assert unmeasured_digest(dict(PINNED), golden, kind=HERE) is None
    rounded_otherwise = {**PINNED, "collect": "c1"}  # same labels, other bits: a changed result here
    problem = unmeasured_digest(rounded_otherwise, golden, kind=HERE)
    assert problem is not None and "differs in collect" in problem and "this kind of machine" in problem


def test_an_unmeasured_kind_must_give_the_pinned_outcomes(tmp_path):
    golden = _golden(tmp_path, ("here", HERE, PINNED))
    other_bits = {**PINNED, "collect": "c1", "table2": "t3"}
    assert unmeasured_digest(other_bits, golden, kind=ELSEWHERE) is None
    for stage in OUTCOME_STAGES:
        problem = unmeasured_digest({**other_bits, stage: "changed"}, golden, kind=ELSEWHERE)
        assert problem is not None and "not measured" in problem and stage in problem


def test_measured_kinds_that_disagree_on_outcomes_pin_none_elsewhere(tmp_path):
    golden = _golden(tmp_path, ("here", HERE, PINNED), ("there", ELSEWHERE, {**PINNED, "collect_labels": "labels1"}))
    assert unmeasured_digest(dict(PINNED), golden, kind={**HERE, "cpu": "a third CPU"}) is not None
    assert unmeasured_digest({**PINNED, "collect_labels": "labels1"}, golden, kind=ELSEWHERE) is None


def test_this_machine_has_a_kind():
    kind = machine_kind()
    assert set(kind) == set(HERE) and all(isinstance(value, str) and value for value in kind.values())
