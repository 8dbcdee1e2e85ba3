"""Instruction generation on the hand-built house: grounded, falsifiable, varied, deterministic."""

import json
import math

import numpy as np
import pytest

from topovln.language import (
    LEVELS,
    InstructionConfig,
    check_instruction,
    generate_instructions,
)
from topovln.language.lexicon import find_mentions


@pytest.fixture(scope="module")
def corpus(house, tools):
    """150 paths with 3 instructions each; every other path has a start heading."""
    rng = np.random.default_rng(7)
    out = []
    for k, path in enumerate(tools.hand_paths(house, 150, seed=1)):
        heading = float(rng.uniform(-math.pi, math.pi)) if k % 2 else None
        out.append((path, generate_instructions(house, path, rng, start_heading=heading)))
    return out


def test_every_generated_instruction_is_grounded(house, corpus):
    bad = [
        (ins.text, f)
        for path, group in corpus
        for ins in group
        if (f := check_instruction(house, path, ins))
    ]
    assert bad == []


def test_false_versions_fail_the_checks(house, corpus, tools):
    tried: dict[str, int] = {}
    for path, group in corpus:
        for ins in group:
            for name, bad in tools.mutants(house, ins):
                tried[name] = tried.get(name, 0) + 1
                assert check_instruction(house, path, bad), f"{name} passed: {bad.text}"
    # Each kind of lie was tried often enough to mean something (door sides are rare here, where
    # paths meet doors square-on; the generated-house tests cover them).
    for name in ("flip turn", "flip landmark", "distance", "final room"):
        assert tried.get(name, 0) >= 10, tried


def test_instructions_of_a_path_differ_in_wording_and_detail(corpus):
    for _, group in corpus:
        assert len({i.text for i in group}) == 3
        assert sorted(i.level for i in group) == sorted(LEVELS)
    mean = {
        lv: np.mean([len(i.claims) for _, g in corpus for i in g if i.level == lv]) for lv in LEVELS
    }
    assert mean["terse"] < mean["medium"] < mean["detailed"]


def test_text_form_and_vocabulary_variety(corpus):
    texts = [i.text for _, g in corpus for i in g]
    for t in texts:
        sentences = [s for s in t.split(". ") if s]
        assert t.endswith(".") and all(s[0].isupper() for s in sentences), t
    first_words = {t.split()[0].lower() for t in texts}
    assert len(first_words) >= 12
    words = {w.strip(".,").lower() for t in texts for w in t.split()}
    for expected in ("walk", "go", "head", "exit", "enter", "past", "left", "right", "stop"):
        assert expected in words
    assert any("then" in t for t in texts) and any(t.startswith("Once you") for t in texts)


def test_claims_are_structured_records(house, corpus):
    kinds = set()
    for path, group in corpus:
        for ins in group:
            assert ins.claims[-1].kind == "stop"
            for c in ins.claims:
                kinds.add(c.kind)
                assert 0 <= c.vertex < len(path)
                assert np.argmin(np.linalg.norm(path - np.array(c.xy), axis=1)) == c.vertex
                if c.kind == "turn" and c.word != "around":
                    assert (c.angle > 0) == c.word.endswith("left")
                if c.kind in ("enter", "exit", "traverse") or (
                    c.kind == "stop" and c.room is not None
                ):
                    assert house.room(c.room).type == c.room_type
            # Every meaningful word lies in a claim's span.
            for m in find_mentions(ins.text):
                assert any(c.span[0] <= m.start and m.end <= c.span[1] for c in ins.claims)
            json.dumps(ins.to_dict())
    assert kinds == {"turn", "exit", "enter", "traverse", "door", "landmark", "distance", "stop"}


def test_disambiguation_of_the_two_bedrooms(corpus):
    texts = " ".join(i.text for _, g in corpus for i in g)
    assert "bedroom with the" in texts


def test_same_seed_same_instructions(house, tools):
    path = tools.hand_paths(house, 1, seed=3)[0]
    a = generate_instructions(house, path, np.random.default_rng(5), start_heading=0.5)
    b = generate_instructions(house, path, np.random.default_rng(5), start_heading=0.5)
    c = generate_instructions(house, path, np.random.default_rng(6), start_heading=0.5)
    assert a == b
    assert [i.text for i in a] != [i.text for i in c]


@pytest.mark.parametrize(
    "path",
    [
        [[6.0, 6.0], [6.3, 7.2], [8.8, 7.8]],  # inside the living room, past the coffee table
        [[6.0, 6.0], [6.3, 6.0]],  # 30 cm
        [[1.99, 2.9], [2.0, 3.1]],  # through a doorway and stop
        [[2.0, 2.0], [2.0, 3.5], [2.0, 2.0]],  # out of the bedroom and back
        [[6.0, 6.0], [6.0, 6.0], [7.0, 6.0]],  # a repeated vertex
    ],
)
def test_odd_paths_still_grounded(house, path):
    path = np.array(path)
    for heading in (None, 1.0):
        for ins in generate_instructions(
            house, path, np.random.default_rng(0), n=4, start_heading=heading
        ):
            assert check_instruction(house, path, ins) == [], ins.text
            assert ins.claims[-1].kind == "stop"


def test_bad_inputs_are_named(house):
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"path: expected an \(N, 2\)"):
        generate_instructions(house, np.zeros((3, 3)), rng)
    with pytest.raises(ValueError, match="zero length"):
        generate_instructions(house, np.array([[1.0, 1.0], [1.0, 1.0]]), rng)
    with pytest.raises(ValueError, match="no point of the path lies in a room"):
        generate_instructions(house, np.array([[20.0, 20.0], [21.0, 20.0]]), rng)
    with pytest.raises(ValueError, match="n must be"):
        generate_instructions(house, np.array([[1.0, 1.0], [2.0, 1.0]]), rng, n=0)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("turn_min_deg", 70.0, "turn_min_deg < slight_max_deg"),
        ("landmark_max_m", 4.0, "landmark_max_m"),
        ("resample_step", -1.0, "resample_step"),
        ("level_weights", (0.0, 0.0, 0.0), "level_weights"),
    ],
)
def test_config_validation(field, value, message):
    with pytest.raises(ValueError, match=message):
        InstructionConfig(**{field: value})


def test_level_weights_choose_levels(house, tools):
    path = tools.hand_paths(house, 1, seed=4)[0]
    cfg = InstructionConfig(level_weights=(0.0, 0.0, 1.0))
    ins = generate_instructions(house, path, np.random.default_rng(0), n=4, config=cfg)
    assert [i.level for i in ins] == ["detailed"] * 4
    assert len({i.text for i in ins}) == 4
