import json

import pytest

from topovln.language.vocab import PAD_INDEX, UNK_INDEX, Vocab, tokenize


def test_tokenize_follows_vlnce_rules():
    # Lower-case, commas and question marks dropped, full stops kept, hyphenated words whole.
    assert tokenize("Turn LEFT, then make a U-turn. Stop?") == [
        "turn",
        "left",
        "then",
        "make",
        "a",
        "u-turn",
        ".",
        "stop",
    ]
    assert tokenize("  walk   past\tthe sofa  ") == ["walk", "past", "the", "sofa"]
    assert tokenize("walk 3 meters.") == ["walk", "3", "meters", "."]
    # habitat splits "'s" off and then on the apostrophe.
    assert tokenize("the bedroom's door") == ["the", "bedroom", "'", "s", "door"]


def test_build_orders_specials_then_first_occurrence_and_counts():
    vocab = Vocab.build(["walk past the sofa.", "walk to the tv."], min_count=2)
    assert vocab.words == ("<pad>", "<unk>", "<s>", "</s>", "walk", "the", ".")
    assert vocab.stoi["<pad>"] == PAD_INDEX == 0 and vocab.stoi["<unk>"] == UNK_INDEX == 1
    assert len(Vocab.build(["a b c"])) == 7


def test_encode_pads_truncates_and_marks_unknown_words():
    vocab = Vocab.build(["turn left ."])
    assert vocab.encode("Turn left.") == [4, 5, 6]
    assert vocab.encode("Turn right.", max_len=6) == [4, UNK_INDEX, 6, 0, 0, 0]
    assert vocab.encode("turn left turn left", max_len=3) == [4, 5, 4]
    with pytest.raises(ValueError, match="max_len"):
        vocab.encode("turn", max_len=0)


def test_decode_round_trip_drops_padding():
    texts = ["Exit the bedroom and turn left.", "Walk down the hallway, then stop."]
    vocab = Vocab.build(texts)
    for text in texts:
        assert vocab.decode(vocab.encode(text, max_len=40)) == " ".join(tokenize(text))
    with pytest.raises(ValueError, match="outside"):
        vocab.decode([len(vocab)])


def test_translation_reads_one_vocabularys_ids_in_another_by_word():
    # The same words, numbered by first occurrence in other train instructions.
    here = Vocab.build(["turn left at the sofa ."])
    there = Vocab.build(["the sofa . turn right"])
    table = here.translation(there)
    ids = here.encode("turn left at the sofa .")
    assert [there.words[table[i]] for i in ids] == ["turn", "<unk>", "<unk>", "the", "sofa", "."]
    assert here.translation(here) == tuple(range(len(here)))
    assert table[PAD_INDEX] == PAD_INDEX and table[UNK_INDEX] == UNK_INDEX


def test_vlnce_dict_round_trip_and_layout():
    vocab = Vocab.build(["exit the bedroom .", "stop ."])
    block = json.loads(json.dumps(vocab.to_vlnce_dict()))
    assert block["PAD_INDEX"] == 0 and block["UNK_INDEX"] == 1
    assert block["num_vocab"] == len(vocab) == len(block["word_list"])
    assert block["itos"] == block["word_list"]
    assert block["word2idx_dict"] == block["stoi"] == {w: i for i, w in enumerate(vocab.words)}
    assert Vocab.from_vlnce_dict(block) == vocab


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"word_list": ["<unk>", "<pad>", "a"]}, "must start with"),
        ({"num_vocab": 99}, "num_vocab"),
        ({"stoi": {"a": 0}}, "stoi"),
        ({"PAD_INDEX": 3}, "PAD_INDEX"),
    ],
)
def test_from_vlnce_dict_rejects_inconsistent_blocks(change, message):
    block = {**Vocab.build(["a b"]).to_vlnce_dict(), **change}
    if "word_list" in change:
        block = {"word_list": change["word_list"]}
    with pytest.raises(ValueError, match=message) as err:
        Vocab.from_vlnce_dict(block, source="train.json.gz")
    assert "train.json.gz" in str(err.value)


def test_words_must_be_unique():
    with pytest.raises(ValueError, match="repeated"):
        Vocab(("<pad>", "<unk>", "a", "a"))
