"""The Van der Laan acceptance scale (Van der Laan, Heino and De Waard, 1997), asked after a drive.

Nine 5-point items between two adjectives; the answer is the box ticked, 1 (left) to 5 (right). Each
item is scored from +2 (the positive adjective) to -2; items 3, 6 and 8 put the positive adjective on
the right, so they are scored mirrored. Usefulness is the mean of items 1, 3, 5, 7 and 9; satisfying
the mean of items 2, 4, 6 and 8 (both from -2 to +2), as the authors define them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

ITEMS = (  # (left, right); the positive adjective is on the left but for items 3, 6 and 8
    ("useful", "useless"),
    ("pleasant", "unpleasant"),
    ("bad", "good"),
    ("nice", "annoying"),
    ("effective", "superfluous"),
    ("irritating", "likeable"),
    ("assisting", "worthless"),
    ("undesirable", "desirable"),
    ("raising alertness", "sleep-inducing"),
)
MIRRORED = frozenset({3, 6, 8})  # item numbers, from 1
USEFULNESS, SATISFYING = (1, 3, 5, 7, 9), (2, 4, 6, 8)
COMMENT_LIMIT = 5000  # characters of free text kept


def item_score(number: int, answer: int) -> int:
    """+2 (positive) to -2 (negative) for the box ``answer`` (1: leftmost) of item ``number``."""
    return answer - 3 if number in MIRRORED else 3 - answer


def score(answers: Sequence[int]) -> dict[str, float]:
    """Usefulness and satisfying of one person's nine answers."""
    scores = {n: item_score(n, a) for n, a in enumerate(answers, start=1)}
    return {
        "usefulness": sum(scores[n] for n in USEFULNESS) / len(USEFULNESS),
        "satisfying": sum(scores[n] for n in SATISFYING) / len(SATISFYING),
    }


def parse(body: Mapping[str, Any]) -> dict[str, Any]:
    """A submitted form as the record kept (answers, item scores, the two scales, the comment); a
    ValueError in one line for anything else."""
    if not isinstance(body, Mapping):
        raise ValueError("the questionnaire must be a JSON object with answers and comment")
    unknown = set(body) - {"answers", "comment"}
    if unknown:
        raise ValueError(f"unknown questionnaire field(s): {', '.join(sorted(unknown))}")
    answers = body.get("answers")
    if not isinstance(answers, list) or len(answers) != len(ITEMS):
        raise ValueError(f"answers must be a list of {len(ITEMS)} boxes ticked, 1 to 5")
    for number, answer in enumerate(answers, start=1):
        if isinstance(answer, bool) or not isinstance(answer, int) or not 1 <= answer <= 5:
            raise ValueError(f"answer to item {number} must be a whole number from 1 to 5, got {answer!r}")
    comment = body.get("comment", "")
    if not isinstance(comment, str):
        raise ValueError("comment must be text")
    return {
        "scale": "Van der Laan et al. (1997)",
        "items": [
            {"left": left, "right": right, "answer": a, "score": item_score(n, a)}
            for n, ((left, right), a) in enumerate(zip(ITEMS, answers, strict=True), start=1)
        ],
        **score(answers),
        "comment": comment[:COMMENT_LIMIT],
    }
