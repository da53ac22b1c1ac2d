"""The results page is written from the summary: each target's verdict and its measured values."""

from dqn_btom.pipeline.paper.page import update_readme, write


def test_the_page_shows_each_target_with_its_numbers_and_the_tables_beside_it(tmp_path):
    (tmp_path / "table1.md").write_text("# Table 1 title\n\n| a |\n|---|\n| 0.62 |\n")
    summary = {
        "grid": {"name": "paper"},
        "runs": "runs/reproduce/paper",
        "machine": "Some CPU, x86_64, 2 cores, Python 3.11.7",
        "finished_at": "2026-12-14 20:00:00",
        "wall_time_s": 1500.0,
        "force": True,
        "targets": {
            "acc_tracking_met": True,
            "acc_tracking_error": {"clear_noon/1.2": 0.21},
            "table1_clear_at_or_above_the_paper": False,
            "table1_clear_learned_acc_success": {"aggressive/ours": 0.55},
        },
    }
    write(summary, tmp_path / "README.md")
    page = (tmp_path / "README.md").read_text()
    assert "--force` from nothing to the results: 25.0 min" in page and "Some CPU" in page
    assert "| yes | clear_noon/1.2: 0.21 |" in page
    assert "| **no** | aggressive/ours: 0.55 |" in page
    assert "## Table 1" in page and "| 0.62 |" in page and "Table 1 title" not in page
    assert "oracle on the learned ACC" not in page  # a target the summary does not hold is left out
    assert "numerics" not in page  # an older summary without the hashes: the line does not invent them


def test_the_machine_line_carries_the_cpu_family_and_the_numerics_hashes(tmp_path):
    summary = {"machine": "Some CPU, x86_64, AVX2, 2 cores, Python 3.11.7", "wall_time_s": 60.0,
               "cpu": "AuthenticAMD family 26 model 2 stepping 1",
               "numerics": {"render": "aaa", "forward": "bbb", "update": "ccc"}, "targets": {}}  # fmt: skip
    write(summary, tmp_path / "README.md")
    line = next(x for x in (tmp_path / "README.md").read_text().splitlines() if x.startswith("- Machine:"))
    assert "Some CPU" in line and "family 26 model 2" in line
    assert "render `aaa` / forward `bbb` / update `ccc`" in line


def test_the_readme_block_between_the_markers_is_rewritten_and_the_rest_kept(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- results:begin -->\nold numbers\n<!-- results:end -->\noutro\n")
    summary = {"wall_time_s": 60.0, "targets": {"acc_no_collision": True, "acc_collision_rate_per_seed": {}}}
    assert update_readme(summary, readme)
    text = readme.read_text()
    assert text.startswith("intro\n<!-- results:begin -->") and text.endswith("<!-- results:end -->\noutro\n")
    assert "old numbers" not in text and "| yes |" in text
    assert "which reused finished runs: 1.0 min" in text  # not a run from nothing: it does not say so
    plain = tmp_path / "PLAIN.md"
    plain.write_text("no markers\n")
    assert not update_readme(summary, plain) and plain.read_text() == "no markers\n"


def test_a_target_judged_by_intervals_shows_each_cell_with_its_interval_and_the_published_comparison(
    tmp_path,
):
    claims = [
        {"target": "table1_clear_learned_acc_success", "cell": "aggressive/ours", "per_seed": [0.5, 0.6],
         "point": 0.55, "low": 0.5, "high": 0.6, "bar": 0.619, "at_least": True, "met": False},
    ]  # fmt: skip
    verdict = {
        "published": "Other CPU", "published_at": "2026-12-01", "this_run": False, "agree": 0, "of": 1,
        "rows": [{"target": "table1_clear_learned_acc_success", "cell": "aggressive/ours",
                  "yours": "0.55 [0.50, 0.60]", "published": "0.70 [0.65, 0.75]", "agree": False}],
    }  # fmt: skip
    summary = {
        "machine": "Some CPU",
        "targets": {"table1_clear_at_or_above_the_paper": False, "table1_clear_learned_acc_success": {}},
        "claims": claims,
        "verdict": [verdict],
    }
    write(summary, tmp_path / "README.md")
    page = (tmp_path / "README.md").read_text()
    assert "| **no** | aggressive/ours: 0.55 [0.50, 0.60] |" in page
    assert "agrees with the published results on 0 of 1 quantities" in page and "published: Other CPU" in page
    assert "## Against the published results: Other CPU" in page
    assert "| 0.55 [0.50, 0.60] | 0.70 [0.65, 0.75] | **no** |" in page
    assert "whole interval clears it" in page  # the rule is stated where the verdicts are
