"""Language: grounded instructions generated from a path through a house, their grounding
checks, and the VLN-CE tokenizer / vocabulary.

Example:
    >>> import numpy as np
    >>> from topovln.language import check_instruction, generate_instructions
    >>> ins = generate_instructions(house, path, np.random.default_rng(0))  # doctest: +SKIP
    >>> [check_instruction(house, path, i) for i in ins]  # doctest: +SKIP
    [[], [], []]
"""

from topovln.language.claims import CLAIM_KINDS, Claim, Instruction
from topovln.language.colours import colour_name
from topovln.language.config import LEVELS, InstructionConfig
from topovln.language.generator import generate_instructions
from topovln.language.grounding import check_instruction
from topovln.language.vocab import PAD_INDEX, UNK_INDEX, Vocab, tokenize

__all__ = [
    "CLAIM_KINDS",
    "LEVELS",
    "PAD_INDEX",
    "UNK_INDEX",
    "Claim",
    "Instruction",
    "InstructionConfig",
    "Vocab",
    "check_instruction",
    "colour_name",
    "generate_instructions",
    "tokenize",
]
