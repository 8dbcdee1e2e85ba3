import pytest

from topovln.language.colours import colour_name
from topovln.language.lexicon import find_mentions


def test_mentions_take_the_longest_phrase():
    found = [
        (m.kind, m.value) for m in find_mentions("Walk by the dining table in the dining room.")
    ]
    assert found == [("furniture", "dining table"), ("room", "dining room")]
    found = [(m.kind, m.value) for m in find_mentions("the bed in the bedroom, then the hall")]
    assert found == [("furniture", "bed"), ("room", "bedroom"), ("room", "hallway")]


def test_mentions_read_synonyms_numbers_and_direction_words():
    text = "Make a U-turn, bear left past the couch and walk about 3 meters or four meters."
    found = [(m.kind, m.value) for m in find_mentions(text)]
    assert found == [
        ("around", "u-turn"),
        ("slight", "bear"),
        ("side", "left"),
        ("furniture", "sofa"),
        ("number", "3"),
        ("distance", "meters"),
        ("number", "4"),
        ("distance", "meters"),
    ]
    m = find_mentions("Go into the lounge")[0]
    assert "Go into the lounge"[m.start : m.end] == "lounge"


@pytest.mark.parametrize(
    ("rgb", "name"),
    [
        ((0.45, 0.62, 0.78), "blue"),  # light blue tiles
        ((0.18, 0.23, 0.40), "blue"),  # navy
        ((0.66, 0.75, 0.62), "green"),  # sage green
        ((0.45, 0.15, 0.20), "red"),  # burgundy
        ((0.70, 0.53, 0.36), "brown"),  # oak
        ((0.85, 0.74, 0.58), "beige"),  # birch
        ((0.93, 0.85, 0.52), "yellow"),
        ((0.78, 0.47, 0.35), "orange"),  # terracotta
        ((0.76, 0.70, 0.85), "purple"),  # lavender
        ((0.72, 0.73, 0.75), "grey"),  # steel
        ((0.08, 0.08, 0.09), "black"),
        ((0.95, 0.95, 0.95), "white"),
        ((0.93, 0.90, 0.82), None),  # ivory: too faint to name
    ],
)
def test_colour_names(rgb, name):
    assert colour_name(rgb) == name


def test_colour_name_rejects_bad_input():
    with pytest.raises(ValueError, match="rgb"):
        colour_name((1.2, 0.0, 0.0))
