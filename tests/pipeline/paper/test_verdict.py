"""A reproduction against the published ones: per claimed quantity, do the two intervals overlap."""

import json

import pytest

from dqn_btom.pipeline.paper.verdict import compare, cpu_type, line, lines, publish, publish_file, verdicts

AVX2 = "AMD EPYC, x86_64, AVX2, 2 cores, Python 3.11.7"


def claim(cell: str, low: float, high: float, target: str = "t") -> dict:
    return {"target": target, "cell": cell, "per_seed": [low, high], "point": (low + high) / 2, "low": low,
            "high": high, "bar": 0.9, "at_least": True, "met": low >= 0.9}  # fmt: skip


def summary(*claims: dict, machine: str = AVX2, at: str = "2026-12-24 10:00:00", seeds=(0, 1, 2)) -> dict:
    grid = {"name": "paper", "seeds": list(seeds)}
    return {"machine": machine, "finished_at": at, "grid": grid, "claims": list(claims)}


@pytest.mark.parametrize(
    ("machine", "expected"),
    [
        (AVX2, "amd-epyc-x86_64-avx2"),
        ("AMD EPYC, x86_64, AVX-512, BF16, 2 cores, Python 3.11.7", "amd-epyc-x86_64-avx-512-bf16"),
        ("Intel(R) Xeon(R) Platinum, x86_64, AVX-512, BF16 + AMX, 2 cores, Python 3.11.7",
         "intel-r-xeon-r-platinum-x86_64-avx-512-bf16-amx"),
        ("", "unknown"),
    ],
)  # fmt: skip
def test_a_published_file_is_named_for_the_cpu_type_not_the_cores_or_python(machine, expected):
    assert cpu_type(machine) == expected


def test_quantities_agree_where_their_intervals_overlap_and_not_where_one_has_none():
    yours = summary(claim("a", 0.8, 0.9), claim("b", 0.5, 0.6), claim("c", float("nan"), float("nan")))
    theirs = summary(claim("a", 0.85, 0.95), claim("b", 0.7, 0.8), claim("c", 0.1, 0.2), claim("d", 0, 1),
                     machine="AMD EPYC, x86_64, AVX-512, 2 cores, Python 3.11.7")  # fmt: skip
    found = compare(yours, theirs)
    assert [(r["cell"], r["agree"]) for r in found["rows"]] == [("a", True), ("b", False), ("c", False)]
    assert (found["agree"], found["of"], found["this_run"]) == (1, 3, False)  # "d": not claimed here
    assert found["without_interval"] == 1  # "c": said apart from "b"'s real disagreement
    text = line(found, AVX2)
    assert text.startswith(
        "Your reproduction agrees with the published results on 1 of 3 quantities (95% intervals over "
        "seeds overlap, 1 of the rest without an interval on one side;"
    )
    assert "yours: AMD EPYC, x86_64, AVX2" in text and "published: AMD EPYC, x86_64, AVX-512" in text


def test_a_published_run_compared_with_itself_says_so():
    same = summary(claim("a", 0.8, 0.9))
    assert compare(same, same)["this_run"] and "the published run is this one" in line(
        compare(same, same), AVX2
    )


def test_publish_keeps_the_claims_per_cpu_type_and_every_published_file_is_compared(tmp_path):
    path = publish(summary(claim("a", 0.8, 0.9)), tmp_path / "published")
    assert path.name == "paper-amd-epyc-x86_64-avx2-seeds-0-1-2.json"
    assert json.loads(path.read_text())["claims"][0]["cell"] == "a"
    publish(summary(claim("a", 0.1, 0.2), machine="Intel Xeon, x86_64, AVX-512, 2 cores, Python 3.11.7"),
            tmp_path / "published")  # fmt: skip
    ten = publish(summary(claim("a", 0.7, 0.75), seeds=range(10)), tmp_path / "published")
    assert ten.name == "paper-amd-epyc-x86_64-avx2-seeds-0-1-2-3-4-5-6-7-8-9.json"
    assert path.is_file()  # beside it
    found = verdicts(summary(claim("a", 0.85, 0.95), at="later"), tmp_path / "published")
    assert [(v["published"].split(",")[0], len(v["published_seeds"]), v["agree"]) for v in found] == [
        ("AMD EPYC", 10, 0),
        ("AMD EPYC", 3, 1),
        ("Intel Xeon", 3, 0),
    ]  # in the files' order
    assert "2026-12-24 10:00:00, 10 seeds)" in line(found[0], AVX2)
    assert verdicts(summary(), tmp_path / "none") == [] and verdicts(summary(), None) == []
    assert lines(summary(), tmp_path / "none") == [
        f"no published results of grid paper in {tmp_path / 'none'}/ to compare with"
    ]
    quick = {**summary(claim("a", 0.85, 0.95)), "grid": {"name": "quick"}}
    assert verdicts(quick, tmp_path / "published") == []  # another grid's results are not compared


@pytest.mark.parametrize(
    ("content", "message"),
    [(None, "is missing: reproduce first"), ("{not json", "is not a summary"), ("[1]", "is not a summary"),
     ('{"machine": "x"}', "no claims to publish"),
     ('{"grid": {"name": "paper", "seeds": [0]}, "claims": [{"target": "t"}]}', "names no machine")],
)  # fmt: skip
def test_publishing_a_summary_that_is_not_there_or_not_one_is_one_line_and_writes_nothing(
    tmp_path, content, message
):
    if content is not None:
        (tmp_path / "summary.json").write_text(content)
    with pytest.raises(ValueError, match=message):
        publish_file(tmp_path / "summary.json", tmp_path / "published")
    assert not (tmp_path / "published").exists()


def test_the_verdict_says_whether_the_two_machines_numerics_agree_and_publish_keeps_them(tmp_path):
    ours = {**summary(claim("a", 0.8, 0.9)), "cpu": "AuthenticAMD family 26", "numerics": {"render": "1"}}
    theirs = {**ours, "finished_at": "earlier"}
    assert compare(ours, theirs)["same_numerics"] is True
    assert "; the same numerics: a seed's runs should match)" in line(compare(ours, theirs), AVX2)
    other = {**theirs, "numerics": {"render": "2"}}
    assert compare(ours, other)["same_numerics"] is False
    assert line(compare(ours, other), AVX2).endswith("; other numerics)")
    older = summary(claim("a", 0.8, 0.9), at="earlier")  # published before the hashes were recorded
    found = compare(ours, older)
    assert found["same_numerics"] is None and "numerics" not in line(found, AVX2)
    kept = json.loads(publish(ours, tmp_path).read_text())
    assert (kept["cpu"], kept["numerics"]) == ("AuthenticAMD family 26", {"render": "1"})
