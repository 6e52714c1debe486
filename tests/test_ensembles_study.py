"""experiments/ensembles.py: every setting's S and E runs compose into valid training configs, and the paper's
Adv. maps onto the right MPE team (the prey: simple_tag's good agent, ensemble_tag's adversary)."""
from __future__ import annotations

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "experiments"))
import ensembles as study  # noqa: E402


def test_every_setting_composes():
    from jaxmarl_pe.config import compose

    for setting, s in study.SETTINGS.items():
        single, ensemble = compose(study.run_args(setting, "S")), compose(study.run_args(setting, "E"))
        assert single.scenario == ensemble.scenario == s["scenario"]
        assert (single.good_ensemble, single.adversary_ensemble) == (1, 1)
        assert (ensemble.good_ensemble, ensemble.adversary_ensemble) == (s["K"], s["K"])
        assert ensemble.buffer_size * s["K"] >= study.BUFFER > (ensemble.buffer_size - 1) * s["K"]


def test_the_papers_adversary_is_the_prey():
    # cells are keyed (Adv. kind, AG. kind); team_runs returns (run for MPE's good team, run for MPE's adversaries)
    assert study.team_runs("pp", "E", "S") == ("E", "S")  # simple_tag: the prey is MPE's good agent
    assert study.team_runs("pp2017", "E", "S") == ("S", "E")  # ensemble_tag: the prey is MPE's adversary
    assert study.team_runs("ka", "E", "S") == ("S", "E")
    assert study.SETTINGS["pp2017"]["metric"] == "caught_frames_per_episode"
