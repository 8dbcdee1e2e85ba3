"""The grounding checker on hand-written instructions: true ones pass, each kind of lie fails."""

from dataclasses import replace

import numpy as np
import pytest

from topovln.language import check_instruction

# Bedroom 0 -> hallway -> living room 4 (see conftest's map). Vertices at arc lengths
# 0, 1.562, 2.762, 6.841, 8.041, 10.25.
PATH = np.array([[3.0, 1.2], [2.0, 2.4], [2.0, 3.6], [6.0, 4.4], [6.0, 5.6], [6.2, 7.8]])
END = 10.25
TEXT = (
    "Exit the bedroom and turn right. Walk forward about 4 meters, then turn left into the "
    "living room. Walk past the coffee table on your right and stop next to the sofa."
)


def claims_of_text(tools):
    table = tools.arc_of(PATH, (6.9, 7.2))
    return [
        ("Exit the bedroom", "exit", 2.21, {"room": 0, "room_type": "bedroom"}),
        ("turn right", "turn", 2.762, {"s_end": 2.762}),
        ("Walk forward about 4 meters", "distance", 2.762, {"s_end": 6.841, "metres": 4.0}),
        ("turn left", "turn", 6.841, {"s_end": 6.841}),
        ("into the living room", "enter", 7.49, {"room": 4, "door": 3}),
        ("Walk past the coffee table on your right", "landmark", table, {"furniture": (12,)}),
        ("stop next to the sofa", "stop", END, {"furniture": (10,)}),
    ]


@pytest.fixture()
def good(tools):
    return tools.build(TEXT, PATH, claims_of_text(tools))


def failures(house, ins, path=PATH):
    return check_instruction(house, path, ins)


def test_true_instruction_passes(house, good):
    assert failures(house, good) == []


def test_flipped_turn_fails(house, good, tools):
    bad = tools.reword(good, "turn right", "turn left")
    assert any("turn claim 'turn left'" in f and "deg" in f for f in failures(house, bad))
    bad = tools.reword(good, "turn right", "bear right")  # a slight turn is not a 79 deg one
    assert any("turn claim 'bear right'" in f for f in failures(house, bad))


def test_flipped_side_fails(house, good, tools):
    bad = tools.reword(good, "on your right", "on your left")
    assert any("not on the left" in f for f in failures(house, bad))


def test_wrong_distance_fails(house, good, tools):
    bad = tools.reword(good, "about 4 meters", "about 7 meters")
    assert any("not about 7" in f for f in failures(house, bad))


def test_wrong_final_room_fails(house, tools):
    text = TEXT.replace("stop next to the sofa", "stop in the kitchen")
    items = claims_of_text(tools)[:-1] + [("stop in the kitchen", "stop", END, {"room": 1})]
    assert any(
        "ends in room 4, not room 1" in f for f in failures(house, tools.build(text, PATH, items))
    )
    # The right type with another room's id is caught too.
    text = TEXT.replace("stop next to the sofa", "stop in the living room")
    items = claims_of_text(tools)[:-1] + [("stop in the living room", "stop", END, {"room": 3})]
    assert failures(house, tools.build(text, PATH, items))


def test_far_or_wrong_landmark_fails(house, good, tools):
    # The tv stands 2.5 m from the goal: not "next to" it.
    bad = tools.reword(good, "the sofa", "the tv")
    bad = replace(bad, claims=bad.claims[:-1] + (replace(bad.claims[-1], furniture=(11,)),))
    assert any("no tv of the goal room" in f for f in failures(house, bad))
    # The fridge is in the kitchen, a room the path never enters.
    bad = tools.reword(good, "coffee table on your right", "fridge")
    claims = [replace(c, furniture=(3,)) if c.kind == "landmark" else c for c in bad.claims]
    assert any(
        "never enters room 1" in f for f in failures(house, replace(bad, claims=tuple(claims)))
    )


def test_unclaimed_words_and_wrong_order_fail(house, good, tools):
    extra = replace(good, text=good.text + " Turn left.")
    assert any("belongs to no claim" in f for f in failures(house, extra))
    # Entering the living room said before leaving the bedroom.
    text = "Go into the living room. Exit the bedroom. Stop next to the sofa."
    items = [
        ("into the living room", "enter", 7.49, {"room": 4}),
        ("Exit the bedroom", "exit", 2.21, {"room": 0}),
        ("Stop next to the sofa", "stop", END, {"furniture": (10,)}),
    ]
    found = failures(house, tools.build(text, PATH, items))
    assert any("happens earlier" in f for f in found)
    assert any("room change named after" in f for f in found)


def test_ordinal_doors(house, tools):
    # Walking east along the hallway, door 2 (x=1.5) and then door 3 (x=6) are on the left.
    path = np.array([[0.5, 4.0], [6.0, 4.4], [6.0, 5.6], [6.5, 7.0]])
    text = "Take the second door on your left. Stop in the living room."
    items = [
        (
            "Take the second door on your left",
            "door",
            tools.arc_of(path, (6.0, 5.0)),
            {"door": 3, "s_ref": 4.0},
        ),
        ("Stop in the living room", "stop", tools.arc_of(path, (6.5, 7.0)), {"room": 4}),
    ]
    ins = tools.build(text, path, items)
    assert failures(house, ins, path) == []
    for wrong in ("first", "third"):
        assert any(
            "door number 2" in f for f in failures(house, tools.reword(ins, "second", wrong), path)
        )
    assert any("not right" in f for f in failures(house, tools.reword(ins, "left", "right"), path))


def test_initial_turn_is_measured_from_the_start_heading(house, tools):
    text = "Turn around and exit the bedroom. Stop next to the sofa in the living room."
    items = [
        ("Turn around", "turn", 0.0, {"s_end": 0.0}),
        ("exit the bedroom", "exit", 2.21, {"room": 0}),
        ("Stop next to the sofa in the living room", "stop", END, {"furniture": (10,), "room": 4}),
    ]
    first_leg = float(np.arctan2(1.2, -1.0))
    assert failures(house, tools.build(text, PATH, items, first_leg + np.pi)) == []
    assert any("turns" in f for f in failures(house, tools.build(text, PATH, items, first_leg)))
    assert any("start heading" in f for f in failures(house, tools.build(text, PATH, items)))


@pytest.mark.parametrize(
    ("room_phrase", "stop_phrase", "ok"),
    [
        ("the bedroom with the red bed", "the white desk", True),
        ("the bedroom with the desk", "the desk", True),
        ("the bedroom with the beige walls", "the desk", True),
        ("the bedroom with the blue bed", "the desk", False),  # that is the other bedroom
        ("the bedroom with the bed", "the desk", False),  # both bedrooms have a bed
        ("the bedroom with the blue walls", "the desk", False),
        ("the bedroom", "the black desk", False),
    ],
)
def test_colours_and_descriptors(house, tools, room_phrase, stop_phrase, ok):
    path = np.array([[3.0, 4.0], [1.5, 4.4], [1.5, 5.6], [3.0, 6.5]])
    text = f"Go into {room_phrase}. Stop next to {stop_phrase}."
    items = [
        (f"into {room_phrase}", "enter", 2.2, {"room": 3, "door": 2}),
        (f"Stop next to {stop_phrase}", "stop", 4.5, {"furniture": (9,)}),
    ]
    assert (failures(house, tools.build(text, path, items), path) == []) == ok
