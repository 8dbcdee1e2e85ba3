"""The words instructions may use for house things, and a matcher that finds them in text.

The generator picks surface forms from these tables; the grounding checker reads text back with
:func:`find_mentions`, so both sides agree on what "couch" or "hall" refers to without the checker
trusting the generator's own records.

Example:
    >>> [(m.kind, m.value) for m in find_mentions("Walk past the couch into the hall.")]
    [('furniture', 'sofa'), ('room', 'hallway')]
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from topovln.world.house import FURNITURE_CATEGORIES, ROOM_TYPES

ROOM_WORDS: dict[str, tuple[str, ...]] = {
    "bedroom": ("bedroom",),
    "bathroom": ("bathroom", "restroom"),
    "kitchen": ("kitchen",),
    "living room": ("living room", "lounge"),
    "dining room": ("dining room",),
    "office": ("office", "study"),
    "hallway": ("hallway", "hall", "corridor"),
    "laundry room": ("laundry room", "laundry"),
    "game room": ("game room", "games room"),
}

FURNITURE_WORDS: dict[str, tuple[str, ...]] = {
    "bed": ("bed",),
    "nightstand": ("nightstand", "bedside table"),
    "wardrobe": ("wardrobe", "closet"),
    "toilet": ("toilet",),
    "sink": ("sink",),
    "bathtub": ("bathtub", "tub"),
    "fridge": ("fridge", "refrigerator"),
    "stove": ("stove", "oven"),
    "counter": ("counter",),
    "sofa": ("sofa", "couch"),
    "tv": ("tv", "television"),
    "coffee table": ("coffee table",),
    "pool table": ("pool table", "billiards table"),
    "dining table": ("dining table",),
    "chair": ("chair",),
    "desk": ("desk",),
    "bookshelf": ("bookshelf", "bookcase"),
    "plant": ("plant", "potted plant"),
    "washing machine": ("washing machine", "washer"),
    "dryer": ("dryer",),
    "armchair": ("armchair",),
    "dresser": ("dresser", "chest of drawers"),
    "shower": ("shower",),
    "cabinet": ("cabinet",),
}

COLOUR_WORDS = (
    "white",
    "grey",
    "black",
    "red",
    "orange",
    "yellow",
    "green",
    "blue",
    "purple",
    "pink",
    "brown",
    "beige",
)
NUMBER_WORDS = ("one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten")
ORDINAL_WORDS = ("first", "second", "third")

# Words that carry a checkable meaning; every occurrence must sit inside some claim's span.
SIDE_WORDS = ("left", "right", "ahead")
AROUND_WORDS = ("around", "u-turn")
SLIGHT_WORDS = ("slight", "slightly", "bear", "veer")
DOOR_WORDS = ("door", "doorway")
DISTANCE_WORDS = ("meter", "meters", "steps", "straight")
STOP_WORDS = ("stop", "wait")
PLACE_WORDS = ("middle", "center")

_PLAIN_KINDS = {
    "side": SIDE_WORDS,
    "around": AROUND_WORDS,
    "slight": SLIGHT_WORDS,
    "door": DOOR_WORDS,
    "distance": DISTANCE_WORDS,
    "stop": STOP_WORDS,
    "place": PLACE_WORDS,
    "colour": COLOUR_WORDS,
    "ordinal": ORDINAL_WORDS,
}


def _phrase_table() -> dict[tuple[str, ...], tuple[str, str]]:
    table: dict[tuple[str, ...], tuple[str, str]] = {}
    for kind, words in (("room", ROOM_WORDS), ("furniture", FURNITURE_WORDS)):
        for value, forms in words.items():
            for form in forms:
                table[tuple(form.split())] = (kind, value)
    for kind, words in _PLAIN_KINDS.items():
        for w in words:
            table[(w,)] = (kind, w)
    for i, w in enumerate(NUMBER_WORDS, start=1):
        table[(w,)] = ("number", str(i))
    return table


_PHRASES = _phrase_table()
_LONGEST = max(len(k) for k in _PHRASES)
_WORD = re.compile(r"[\w-]+")

if set(ROOM_WORDS) != set(ROOM_TYPES) or set(FURNITURE_WORDS) != set(FURNITURE_CATEGORIES):
    raise RuntimeError("lexicon.py: ROOM_WORDS / FURNITURE_WORDS must name every type in house.py")


@dataclass(frozen=True)
class Mention:
    """A meaningful phrase found in text: ``kind`` (room, furniture, side, around, slight, door,
    distance, stop, place, colour, ordinal, number), canonical ``value`` (room type, category, the
    word itself, or the number as digits) and character span ``[start, end)``."""

    kind: str
    value: str
    start: int
    end: int


def find_mentions(text: str) -> list[Mention]:
    """Meaningful phrases of ``text`` in order, longest match first ("dining table" is one
    furniture mention, not a room word and a table); digits count as numbers."""
    words = [(m.group().lower(), m.start(), m.end()) for m in _WORD.finditer(text)]
    out: list[Mention] = []
    i = 0
    while i < len(words):
        for n in range(min(_LONGEST, len(words) - i), 0, -1):
            key = tuple(w for w, _, _ in words[i : i + n])
            hit = _PHRASES.get(key)
            if hit is None and n == 1 and key[0].isdigit():
                hit = ("number", str(int(key[0])))
            if hit is not None:
                out.append(Mention(hit[0], hit[1], words[i][1], words[i + n - 1][2]))
                i += n
                break
        else:
            i += 1
    return out
