"""experiments.infer_policies (fig:approx): the convergence episode, the difference interval and the report's
refusal to overwrite results when nothing has finished."""

from __future__ import annotations

import numpy as np

from experiments import infer_policies as study
from jaxmarl_pe.stats import bootstrap_diff_ci


def test_convergence_episode_is_the_first_logged_episode_below_the_threshold():
    episodes = np.asarray([1000, 2000, 3000, 4000])
    dist = np.asarray([[0.5, 0.34, 0.3, 0.1], [0.5, 0.4, 0.38, 0.36]])  # the threshold is 0.35
    conv = study.converged_episode(episodes, dist)
    assert conv[0] == 2000 and np.isnan(conv[1])


def test_difference_interval_covers_the_difference_of_means():
    lo, hi = bootstrap_diff_ci([90, 92, 94, 96], [50, 52, 54, 56])
    assert 36 < lo < 40 < hi < 44  # the means differ by 40; each row spans +-3
    lo, hi = bootstrap_diff_ci([90, 92, 94, 96], [90, 92, 94, 96])
    assert lo < 0 < hi


def test_report_with_nothing_finished_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(study, "RESULTS", tmp_path / "results")
    assert study.report(tmp_path / "runs", "python -m experiments.infer_policies report") == 0
    assert "no finished row" in capsys.readouterr().out and not (tmp_path / "results").exists()
