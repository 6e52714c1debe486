"""Fakes of the appendix study's results for its tests: a cell's summary and a finished run directory."""

from __future__ import annotations

import json

from experiments import appendix_runs as spec


def cell(**means):
    """A cell's stochastic summary: each metric's mean, a 95% interval of mean +- 1 and the mean as its one seed."""
    return {k: {"mean": v, "ci95": (v - 1, v + 1), "per_seed": [v]} for k, v in means.items()}


def fake_run(d, per_seed, scenario="simple_tag"):
    """A finished run directory with `per_seed` as both evaluations; metrics/ left empty."""
    (d / "metrics").mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"scenario": scenario}))
    (d / "provenance.json").write_text(json.dumps({"commit": "c", "train_wall_s": 60.0}))
    for actions in spec.EVAL_ACTIONS:
        (d / f"eval_{actions}.json").write_text(json.dumps({"per_seed": per_seed}))
    return d
