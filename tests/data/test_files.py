"""Episode files: writing, reading back, and strict errors naming file, episode and field."""

import gzip
import json
import math

import pytest

from topovln.data.episode import FORWARD, N_ACTIONS, STOP, Episode, GroundTruth, episode_to_vlnce
from topovln.data.files import (
    episodes_file,
    ground_truth_file,
    load_ground_truth,
    load_split,
    load_vocab,
    write_split,
)
from topovln.language.vocab import Vocab
from topovln.sim.kinematics import Action
from topovln.world.geometry import TURN_RAD

VOCAB = Vocab.build(["Walk past the sofa and stop.", "Turn left into the kitchen."])


def episode(eid: int, heading_steps: int = 5, node_paths=None) -> Episode:
    text = "Walk past the sofa and turn left."
    return Episode(
        episode_id=eid,
        trajectory_id=1,
        scene_id="house-0000",
        start_position=(1.25, -2.5),
        start_heading=heading_steps * TURN_RAD,
        goal_position=(4.0, 3.125),
        goal_radius=3.0,
        instruction_text=text,
        instruction_tokens=tuple(VOCAB.encode(text, 12)),
        reference_path=((1.25, -2.5), (2.0, 0.0), (4.0, 3.125)),
        geodesic_distance=6.5,
        node_paths={"ag": (3, 1, 2), "predefined": None} if node_paths is None else node_paths,
    )


GT = GroundTruth(((1.25, -2.5), (1.25, -2.5), (1.5, -2.5)), (2, 1, 0))


@pytest.fixture
def written(tmp_path):
    eps = [episode(7), episode(8, heading_steps=23, node_paths={})]
    write_split(tmp_path, "val_seen", eps, {7: GT, 8: GT}, VOCAB)
    return tmp_path, eps


def test_round_trip(written):
    root, eps = written
    assert load_split(root, "val_seen") == eps
    assert load_ground_truth(root, "val_seen") == {7: GT, 8: GT}
    assert load_vocab(root, "val_seen") == VOCAB
    assert eps[1].start_heading == pytest.approx(math.radians(345))
    doc = json.loads(gzip.decompress(episodes_file(root, "val_seen").read_bytes()))
    assert doc["episodes"][0]["start_position"] == [1.25, 0.0, 2.5]
    assert doc["episodes"][0]["goals"] == [{"position": [4.0, 0.0, -3.125], "radius": 3.0}]
    assert doc["episodes"][0]["info"]["node_paths"] == {"ag": [3, 1, 2], "predefined": None}
    assert "node_paths" not in doc["episodes"][1]["info"]  # none: a plain VLN-CE episode
    assert doc["instruction_vocab"]["PAD_INDEX"] == 0 and doc["instruction_vocab"]["UNK_INDEX"] == 1
    gt = json.loads(gzip.decompress(ground_truth_file(root, "val_seen").read_bytes()))
    assert gt["7"] == {
        "locations": [[1.25, 0.0, 2.5], [1.25, 0.0, 2.5], [1.5, 0.0, 2.5]],
        "forward_steps": 1,
        "actions": [2, 1, 0],
    }


def test_writes_are_reproducible(tmp_path, written):
    root, eps = written
    write_split(tmp_path / "again", "val_seen", eps, {7: GT, 8: GT}, VOCAB)
    for f in (episodes_file, ground_truth_file):
        assert f(root, "val_seen").read_bytes() == f(tmp_path / "again", "val_seen").read_bytes()


def rewrite(path, edit):
    doc = json.loads(gzip.decompress(path.read_bytes()))
    edit(doc)
    path.write_bytes(gzip.compress(json.dumps(doc).encode()))


def _del(keys):
    def edit(doc):
        d = doc["episodes"][1]
        for k in keys[:-1]:
            d = d[k]
        del d[keys[-1]]

    return edit


def _set(keys, value):
    def edit(doc):
        d = doc["episodes"][1]
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value

    return edit


def test_arbitrary_start_rotations_round_to_the_nearest_sector(written, tmp_path):
    """VLN-CE files hold any heading; the agent turns in 15-degree sectors, so the heading is
    rounded and the file's value recorded (and kept when the episode is written again)."""
    root, eps = written
    path = episodes_file(root, "val_seen")
    # yaw = 2 atan2(y, w) + 90 deg: y = sin(-41 deg), w = cos(-41 deg) gives 8 deg -> 15 deg.
    rewrite(
        path,
        _set(
            ["start_rotation"], [0.0, -math.sin(math.radians(41)), 0.0, math.cos(math.radians(41))]
        ),
    )
    first, second = load_split(root, "val_seen")
    assert first.heading_rounded_from is None
    assert second.start_heading == pytest.approx(TURN_RAD)
    assert second.heading_rounded_from == pytest.approx(8.0)
    write_split(tmp_path / "again", "val_seen", [first, second], {7: GT, 8: GT}, VOCAB)
    assert load_split(tmp_path / "again", "val_seen")[1] == second


@pytest.mark.parametrize(
    "edit, field, message",
    [
        (_del(["scene_id"]), "scene_id", "missing field 'scene_id'"),
        (
            _del(["instruction", "instruction_tokens"]),
            "instruction.instruction_tokens",
            "missing field",
        ),
        (_del(["info", "geodesic_distance"]), "info.geodesic_distance", "missing field"),
        (_set(["start_position"], [1.0, 2.0]), "start_position", "expected a list of 3 numbers"),
        (_set(["start_position"], [1.0, "0", 2.0]), "start_position[1]", "a finite number"),
        (_set(["trajectory_id"], "1"), "trajectory_id", "expected an integer"),
        (
            _set(["instruction", "instruction_text"], 5),
            "instruction.instruction_text",
            "non-empty string",
        ),
        (
            _set(["instruction", "instruction_tokens"], [4, -1]),
            "instruction.instruction_tokens[1]",
            "an integer >= 0",
        ),
        (_set(["goals"], []), "goals", "at least 1"),
        (_set(["goals"], [{"position": [0, 0, 0]}]), "goals[0].radius", "missing field"),
        (_set(["reference_path"], [[0, 0, 0]]), "reference_path", "at least 2"),
        (_set(["start_rotation"], [0.3, 0.0, 0.0, 0.954]), "start_rotation", "vertical axis"),
        (_set(["info", "node_paths"], {"ag": [1, 2.5]}), "info.node_paths.ag[1]", "integer"),
        (_set(["info"], []), "info", "an object"),
    ],
)
def test_malformed_episode_names_file_episode_and_field(written, edit, field, message):
    root, _ = written
    path = episodes_file(root, "val_seen")
    rewrite(path, edit)
    with pytest.raises(ValueError) as e:
        load_split(root, "val_seen")
    text = str(e.value)
    assert str(path) in text and "episode 8 (index 1)" in text and f"'{field}'" in text
    assert message in text


def test_episode_without_usable_id_is_named_by_index(written):
    root, _ = written
    rewrite(episodes_file(root, "val_seen"), _set(["episode_id"], "8"))
    with pytest.raises(ValueError, match=r"episode at index 1: field 'episode_id' is '8'"):
        load_split(root, "val_seen")


def test_repeated_episode_id(written):
    root, _ = written
    rewrite(episodes_file(root, "val_seen"), _set(["episode_id"], 7))
    with pytest.raises(ValueError, match="episode 7 \\(index 1\\): field 'episode_id' repeats"):
        load_split(root, "val_seen")


def test_truncated_gzip(written):
    root, _ = written
    path = episodes_file(root, "val_seen")
    path.write_bytes(path.read_bytes()[:-20])
    with pytest.raises(ValueError, match=f"{path}: truncated or corrupt gzip"):
        load_split(root, "val_seen")


def test_bad_json_and_wrong_document(written):
    root, _ = written
    path = episodes_file(root, "val_seen")
    path.write_bytes(gzip.compress(b'{"episodes": [}'))
    with pytest.raises(ValueError, match=f"{path}: not valid JSON"):
        load_split(root, "val_seen")
    path.write_bytes(gzip.compress(b'{"episodes": {}, "instruction_vocab": {}}'))
    with pytest.raises(ValueError, match="field 'episodes' is dict, expected list"):
        load_split(root, "val_seen")
    path.write_bytes(gzip.compress(b'{"episodes": []}'))
    with pytest.raises(ValueError, match="missing field 'instruction_vocab'"):
        load_split(root, "val_seen")


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="train.json.gz: no such file"):
        load_split(tmp_path, "train")
    with pytest.raises(ValueError, match="unknown split 'dev'"):
        load_split(tmp_path, "dev")


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d["8"].pop("actions"), "episode 8: missing field 'actions'"),
        (lambda d: d["8"].update(actions=[2, 1, 1]), "actions ending with STOP"),
        (lambda d: d["8"].update(actions=[2, 9, 0]), "field 'actions[1]' is 9"),
        (lambda d: d["8"].update(forward_steps=2), "field 'forward_steps' is 2, expected 1"),
        (lambda d: d["8"]["locations"].pop(), "field 'locations'"),
        (lambda d: d.update(x={}), "key 'x' is not an episode id"),
    ],
)
def test_malformed_ground_truth(written, edit, message):
    root, _ = written
    path = ground_truth_file(root, "val_seen")
    doc = json.loads(gzip.decompress(path.read_bytes()))
    edit(doc)
    path.write_bytes(gzip.compress(json.dumps(doc).encode()))
    with pytest.raises(ValueError, match=str(path)) as e:
        load_ground_truth(root, "val_seen")
    assert message in str(e.value)


def test_vlnce_dict_of_episode_has_vlnce_keys():
    d = episode_to_vlnce(episode(1))
    assert list(d) == [
        "episode_id",
        "trajectory_id",
        "scene_id",
        "start_position",
        "start_rotation",
        "info",
        "goals",
        "instruction",
        "reference_path",
    ]


def test_action_ids_are_the_simulator_s():
    assert (STOP, FORWARD, N_ACTIONS) == (Action.STOP, Action.FORWARD, len(Action))
