"""How each kind of event on a route is worded: R2R-like templates with synonyms.

The :class:`Writer` methods return ``Part``s (a text fragment and, when the fragment states
something about the path, the fields of the claim it makes: kind, where, what) or whole
:class:`Clause`s of them. Fragments are joined by spaces into clauses;
:mod:`topovln.language.generator` decides which events to mention and how clauses are joined into
sentences.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from topovln.language.colours import colour_name
from topovln.language.config import InstructionConfig
from topovln.language.lexicon import FURNITURE_WORDS, NUMBER_WORDS, ORDINAL_WORDS, ROOM_WORDS
from topovln.language.route import Crossing, Passing, Route, Turn, Visit
from topovln.world.house import Furniture, House

Part = tuple[str, "dict[str, Any] | None"]
T = TypeVar("T")


@dataclass
class Clause:
    """One imperative clause (``imp``), optionally with a subordinate form ("once you ...") that
    can open a sentence; ``s`` orders clauses along the path, ``end`` is where the walker is when
    the clause is done (distances are measured from there)."""

    imp: list[Part]
    sub: list[Part] | None
    s: float
    end: float


class Writer:
    """Words for one house and route, drawing every choice from ``rng``."""

    def __init__(
        self, house: House, route: Route, rng: np.random.Generator, config: InstructionConfig
    ) -> None:
        self.house, self.route, self.rng, self.cfg = house, route, rng, config

    def pick(self, options: Sequence[T]) -> T:
        return options[int(self.rng.integers(len(options)))]

    def chance(self, p: float) -> bool:
        return bool(self.rng.random() < p)

    # -- names -------------------------------------------------------------------------------

    def form(self, forms: tuple[str, ...]) -> str:
        """The usual word (first) most of the time, else a synonym."""
        return forms[0] if len(forms) == 1 or self.chance(0.7) else self.pick(forms[1:])

    def room_word(self, room_type: str) -> str:
        return self.form(ROOM_WORDS[room_type])

    def furniture_word(self, f: Furniture, colour: bool = False) -> str:
        word = self.form(FURNITURE_WORDS[f.category])
        name = colour_name(f.material.rgb) if colour else None
        return f"{name} {word}" if name else word

    def _descriptors(self, room_id: int) -> list[tuple[str, tuple[int, ...]]]:
        """Phrases that tell ``room_id`` apart from the other rooms of its type."""
        room = self.house.room(room_id)
        others = [r for r in self.house.rooms if r.type == room.type and r.id != room_id]
        if not others:
            return []
        other_ids = {r.id for r in others}
        other_cats = {f.category for f in self.house.furniture if f.room in other_ids}
        other_keys = {
            (f.category, colour_name(f.material.rgb))
            for f in self.house.furniture
            if f.room in other_ids
        }
        out: list[tuple[str, tuple[int, ...]]] = []
        seen: set[str] = set()
        for f in self.house.furniture:
            if f.room != room_id or f.category in seen:
                continue
            seen.add(f.category)
            colour = colour_name(f.material.rgb)
            if f.category not in other_cats:
                out.append((f"with the {self.furniture_word(f, colour=self.chance(0.4))}", (f.id,)))
            elif colour is not None and (f.category, colour) not in other_keys:
                out.append((f"with the {self.furniture_word(f, colour=True)}", (f.id,)))
        wall = colour_name(room.wall.rgb)
        if wall is not None and all(colour_name(r.wall.rgb) != wall for r in others):
            out.append((f"with the {wall} walls", ()))
        return out

    def room_ref(self, room_id: int, describe: bool = True) -> tuple[str, dict[str, Any]]:
        """A room's name, with a descriptor ("the bedroom with the blue bed") when another room
        of its type exists; the claim fields name the room and the furniture the descriptor
        relies on."""
        room = self.house.room(room_id)
        text = f"the {self.room_word(room.type)}"
        fields: dict[str, Any] = {"room": room_id, "room_type": room.type, "word": room.type}
        options = self._descriptors(room_id) if describe else []
        if options and self.chance(0.75):
            desc, ids = self.pick(options)
            text, fields["furniture"] = f"{text} {desc}", ids
        return text, fields

    # -- turns -------------------------------------------------------------------------------

    def turn_class(self, angle: float) -> str:
        deg, d = abs(math.degrees(angle)), "left" if angle > 0 else "right"
        if deg >= self.cfg.around_min_deg:
            return "around"
        return f"slight {d}" if deg <= self.cfg.slight_max_deg else d

    def turn(self, s: float, s_end: float, angle: float) -> Part:
        word = self.turn_class(angle)
        if word == "around":
            text = self.pick(("turn around", "turn around", "make a u-turn"))
        elif word.startswith("slight"):
            d = word.split()[1]
            text = self.pick(
                (f"turn slightly {d}", f"bear {d}", f"veer {d}", f"make a slight {d}", f"bear {d}")
            )
        else:
            text = self.pick((f"turn {word}", f"turn {word}", f"make a {word}", f"take a {word}"))
        return text, {"kind": "turn", "s": s, "s_end": s_end, "angle": angle, "word": word}

    def turn_clause(self, t: Turn) -> Clause:
        return Clause([self.turn(t.s, t.s_end, t.angle)], None, t.s, t.s_end)

    # -- rooms and doors ---------------------------------------------------------------------

    def exit(self, visit: Visit) -> Clause:
        ref, fields = self.room_ref(visit.room, describe=False)
        claim = {"kind": "exit", "s": visit.s1, **fields}
        imp = self.pick(("exit", "leave", "walk out of", "go out of", "head out of", "step out of"))
        sub = self.pick(("once you exit", "after leaving", "once you are out of"))
        return Clause([(f"{imp} {ref}", claim)], [(f"{sub} {ref}", claim)], visit.s1, visit.s1)

    def door(self, c: Crossing, with_side: bool, lead: str = "verb") -> Part:
        """Going through the door of crossing ``c``; ``lead`` "through" gives the verbless
        fragment that follows a turn ("turn left through the door")."""
        claim: dict[str, Any] = {"kind": "door", "s": c.s, "door": c.door, "word": "door"}
        door = self.pick(("door", "door", "doorway"))
        if lead == "through":
            return f"through the {door}", claim
        if with_side and c.side in ("left", "right"):
            claim.update(side=c.side, s_ref=c.s_ref)
            ordinal = (
                c.ordinal if c.ordinal is not None and c.ordinal <= len(ORDINAL_WORDS) else None
            )
            if ordinal is not None and (ordinal > 1 or self.chance(0.3)) and self.chance(0.7):
                claim["ordinal"] = ordinal
                which = f"the {ORDINAL_WORDS[ordinal - 1]} {door}"
            else:
                which = f"the {door}"
            verb = self.pick(("go through", "walk through", "take", "pass through"))
            return f"{verb} {which} on your {c.side}", claim
        if with_side and c.side == "ahead":
            claim.update(side="ahead", s_ref=c.s_ref)
            verb = self.pick(("go through", "walk through", "continue through"))
            return f"{verb} the {door} {self.pick(('ahead', 'ahead of you'))}", claim
        verb = self.pick(("go through", "walk through", "pass through", "head through"))
        return f"{verb} the {door}", claim

    def door_sub(self, c: Crossing) -> Part:
        claim = {"kind": "door", "s": c.s, "door": c.door, "word": "door"}
        return self.pick(
            ("after going through the door", "once through the doorway", "once you pass the door")
        ), claim

    def enter(self, c: Crossing, lead: str, side: bool) -> Part:
        """Entering the room of crossing ``c``. ``lead`` "verb": "walk into the kitchen";
        "into": "into the kitchen" (after a door or turn fragment); "sub": "once you enter ..."."""
        ref, fields = self.room_ref(self.route.visits[c.index].room)
        claim = {"kind": "enter", "s": c.s, "door": c.door, **fields}
        if side and c.side in ("left", "right") and "furniture" not in fields:
            ref = f"{ref} on your {c.side}"
            claim.update(side=c.side, s_ref=c.s_ref)
        if lead == "into":
            return f"into {ref}", claim
        if lead == "sub":
            opener = self.pick(
                ("once you enter", "when you reach", "after entering", "once you are in")
                + ("when you get to", "once inside")
            )
            return f"{opener} {ref}", claim
        verb = self.pick(
            ("walk into", "go into", "head into", "move into", "step into", "enter", "enter")
            + ("continue into",)
        )
        return f"{verb} {ref}", claim

    def traverse(self, visit: Visit, start: float) -> Clause:
        room = self.house.room(visit.room)
        ref, fields = self.room_ref(visit.room, describe=False)
        claim = {"kind": "traverse", "s": start, "s_end": visit.s1, **fields}
        if room.type == "hallway":
            imp = self.pick(("walk down", "go down", "head down", "continue down", "walk along"))
            sub = self.pick(("after walking down", "after going down"))
        else:
            imp = self.pick(("walk across", "cross", "walk through", "go across"))
            sub = self.pick(("after crossing", "after walking across"))
        return Clause([(f"{imp} {ref}", claim)], [(f"{sub} {ref}", claim)], start, visit.s1)

    # -- landmarks, distances, stop ---------------------------------------------------------

    def landmark(self, passings: list[Passing]) -> Clause:
        fs = [self.house.furniture[p.furniture] for p in passings]
        s = float(np.mean([p.s for p in passings]))
        colour = self.chance(0.3)
        names = [f"the {self.furniture_word(f, colour=colour)}" for f in fs]
        claim: dict[str, Any] = {
            "kind": "landmark",
            "s": s,
            "furniture": tuple(f.id for f in fs),
            "word": " and ".join(f.category for f in fs),
        }
        if len(fs) == 2:
            verb = self.pick(("walk between", "go between", "pass between", "head between"))
            what = f"{names[0]} and {names[1]}"
            sub = f"after walking between {what}"
        else:
            what = names[0]
            side = passings[0].side
            if side is not None and self.chance(0.5):
                claim.update(side=side, s_ref=passings[0].s)
                what = f"{what} on your {side}"
            verb = self.pick(
                ("walk past", "go past", "pass", "continue past", "head past", "move past")
                + ("walk by",)
            )
            sub = self.pick(("after passing", "once you pass", "once you are past")) + f" {what}"
        return Clause([(f"{verb} {what}", claim)], [(sub, claim)], s, s)

    def distance(self, s0: float, s1: float) -> Clause:
        m = s1 - s0
        claim: dict[str, Any] = {"kind": "distance", "s": s0, "s_end": s1, "measured": m}
        if m < 1.5:
            claim.update(word="few steps", metres=m)
            text = self.pick(
                ("take a few steps forward", "walk a few steps", "take a couple of steps")
                + ("go forward a few steps",)
            )
        else:
            n = int(round(m))
            num = NUMBER_WORDS[n - 1] if n <= len(NUMBER_WORDS) and self.chance(0.5) else str(n)
            claim.update(word="meters", metres=float(n))
            text = self.pick(
                (f"walk forward about {num} meters", f"go straight for about {num} meters")
                + (f"continue straight about {num} meters", f"walk about {num} meters")
                + (f"go forward roughly {num} meters",)
            )
        return Clause([(text, claim)], None, s0, s1)

    def stop(self, place: str, name_room: bool, describe: bool) -> Clause:
        """The stop clause; ``place`` is "furniture", "doorway", "middle", "room" or "here"
        (only right after the goal room was entered near the goal). ``describe`` allows a
        descriptor for the room (when no earlier phrase named it)."""
        route, L = self.route, self.route.length
        goal = route.visits[-1].room
        claim: dict[str, Any] = {"kind": "stop", "s": L, "word": place}
        verb = self.pick(("stop", "stop", "wait"))
        if place == "here":
            text = self.pick(("stop", "stop there", "wait there"))
        elif place == "furniture":
            f = self.house.furniture[route.stop_furniture[0]]
            prep = self.pick(("next to", "by", "beside", "near", "next to"))
            text = f"{verb} {prep} the {self.furniture_word(f, colour=self.chance(0.3))}"
            claim["furniture"] = (f.id,)
            if name_room:
                ref, fields = self.room_ref(goal, describe)
                text = f"{text} in {ref}"
                claim.update(fields, furniture=(f.id, *fields.get("furniture", ())), word=place)
        elif place == "doorway":
            door = self.house.doors[route.stop_door]
            other = door.rooms[0] if door.rooms[1] == goal else door.rooms[1]
            # "the doorway of the bathroom" names the room behind the door, not the hallway.
            named = other if self.house.room(other).type != "hallway" and self.chance(0.7) else goal
            ref, fields = self.room_ref(named, describe=False)
            claim.update(fields, door=door.id, word=place)
            text = self.pick((f"{verb} in the doorway of {ref}", f"{verb} at the door of {ref}"))
        else:
            ref, fields = self.room_ref(goal, describe)
            claim.update(fields, word=place)
            if place == "middle":
                text = f"{verb} in the {self.pick(('middle', 'center'))} of {ref}"
            else:
                text = f"{verb} {self.pick(('in', 'inside'))} {ref}"
        return Clause([(text, claim)], None, L, L)
