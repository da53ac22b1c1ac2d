"""The Van der Laan acceptance scale as its authors score it (dqn_btom/drive/questionnaire.py)."""

import pytest

from dqn_btom.drive import questionnaire


def test_the_leftmost_box_everywhere_scores_the_mirrored_items_negative():
    # left is positive for items 1, 2, 4, 5, 7, 9 (+2) and negative for 3, 6, 8 (-2)
    scores = questionnaire.score([1] * 9)
    assert scores["usefulness"] == pytest.approx((2 - 2 + 2 + 2 + 2) / 5)  # items 1, 3, 5, 7, 9
    assert scores["satisfying"] == pytest.approx((2 + 2 - 2 - 2) / 4)  # items 2, 4, 6, 8


def test_the_most_positive_answers_score_plus_two_on_both_scales():
    best = [5 if n in questionnaire.MIRRORED else 1 for n in range(1, 10)]
    assert questionnaire.score(best) == {"usefulness": 2.0, "satisfying": 2.0}
    assert questionnaire.score([3] * 9) == {"usefulness": 0.0, "satisfying": 0.0}


def test_a_record_keeps_every_answer_its_score_and_the_comment():
    record = questionnaire.parse({"answers": [2, 2, 4, 2, 2, 4, 2, 4, 2], "comment": "smooth"})
    assert [i["score"] for i in record["items"]] == [1] * 9
    assert record["usefulness"] == record["satisfying"] == 1.0
    assert record["comment"] == "smooth" and record["items"][2] == {
        "left": "bad",
        "right": "good",
        "answer": 4,
        "score": 1,
    }


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ({"answers": [3] * 8}, "a list of 9 boxes"),
        ({"answers": [3] * 8 + [6]}, "item 9 must be a whole number from 1 to 5, got 6"),
        ({"answers": [3] * 8 + [True]}, "item 9"),
        ({"answers": [3] * 8 + [2.5]}, "item 9"),
        ({"answers": [3] * 9, "comment": 4}, "comment must be text"),
        ({"answers": [3] * 9, "mood": "ok"}, "unknown questionnaire field(s): mood"),
        ([3] * 9, "a JSON object"),
    ],
)
def test_a_malformed_form_is_refused_in_one_line(body, message):
    with pytest.raises(ValueError, match=None) as error:
        questionnaire.parse(body)
    assert message in str(error.value) and "\n" not in str(error.value)
