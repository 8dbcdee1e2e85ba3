import json

import pytest

from topovln.world import House, generate_house, load_house, save_house
from topovln.world.house_io import house_from_dict


@pytest.fixture(scope="module")
def house():
    return generate_house(2)


def test_json_round_trip_is_exact(house):
    text = house.to_json()
    back = House.from_json(text)
    assert back == house
    assert back.to_json() == text


def test_save_and_load_atomically(house, tmp_path):
    path = tmp_path / "sub" / "house.json"
    save_house(house, path)
    assert load_house(path) == house
    save_house(generate_house(3), path)  # replaces the file
    assert load_house(path).seed == 3
    assert sorted(p.name for p in path.parent.iterdir()) == ["house.json"]  # no temp file left


def _doc(house):
    return json.loads(house.to_json())


def test_missing_field_names_source_and_path(house):
    doc = _doc(house)
    del doc["rooms"][3]["x0"]
    with pytest.raises(ValueError, match=r"my\.json: field rooms\[3\]\.x0 = '<missing>'"):
        house_from_dict(doc, "my.json")


def test_wrong_type_names_value_and_expectation(house):
    doc = _doc(house)
    doc["rooms"][1]["x0"] = "left"
    with pytest.raises(ValueError, match=r"rooms\[1\]\.x0 = 'left': expected a number"):
        house_from_dict(doc, "h.json")
    doc = _doc(house)
    doc["furniture"][0]["material"]["rgb"] = [0.1, 0.2]
    with pytest.raises(ValueError, match=r"furniture\[0\]\.material\.rgb .*a list of 3 items"):
        house_from_dict(doc, "h.json")
    doc = _doc(house)
    doc["seed"] = True
    with pytest.raises(ValueError, match=r"field seed = True: expected an integer"):
        house_from_dict(doc, "h.json")


def test_unknown_field_and_bad_meaning_are_rejected(house):
    doc = _doc(house)
    doc["doors"][0]["colour"] = "red"
    with pytest.raises(ValueError, match=r"doors\[0\]\.colour .*no such field in Door"):
        house_from_dict(doc, "h.json")
    doc = _doc(house)
    doc["rooms"][0]["type"] = "ballroom"
    with pytest.raises(ValueError, match=r"rooms\[0\]\.type = 'ballroom'"):
        house_from_dict(doc, "h.json")
    doc = _doc(house)
    doc["doors"][0]["rooms"] = [0, 99]
    with pytest.raises(ValueError, match=r"doors\[0\]\.rooms = \[0, 99\]"):
        house_from_dict(doc, "h.json")
    doc = _doc(house)
    doc["furniture"][2]["category"] = "piano"
    with pytest.raises(ValueError, match=r"furniture\[2\]\.category = 'piano'"):
        house_from_dict(doc, "h.json")


def test_unreadable_input_names_the_file(tmp_path):
    with pytest.raises(ValueError, match="broken.json: not valid house JSON"):
        House.from_json("{not json", "broken.json")
    with pytest.raises(ValueError, match="nowhere.json: cannot read"):
        load_house(tmp_path / "nowhere.json")
    with pytest.raises(ValueError, match=r"x\.json: field House = \[\]"):
        house_from_dict([], "x.json")
