"""The signalling-game measures of experiments/speaker_messages.py, on hand numbers."""

import math

import numpy as np
import pytest

from experiments import speaker_messages as sm


def test_mutual_information_of_a_separating_and_a_pooling_speaker():
    assert sm.mutual_information_bits(np.eye(3)) == pytest.approx(math.log2(3))
    pooled = np.array([[0, 1, 0], [1, 0, 0], [0, 1, 0]], float)  # goals 0 and 2 share message 1
    # marginal (1/3, 2/3, 0): goal 1 gives log2(3), goals 0 and 2 give log2(3/2) each
    assert sm.mutual_information_bits(pooled) == pytest.approx((math.log2(3) + 2 * math.log2(1.5)) / 3)
    assert sm.mutual_information_bits(np.full((3, 3), 1 / 3)) == pytest.approx(0.0)
    assert sm.pooled_goals(pooled) == [(0, 2)]
    assert sm.pooled_goals(np.eye(3)) == []
    assert sm.pooled_goals(np.array([[0.3, 0.4, 0.3], [0.3, 0.4, 0.3], [1, 0, 0]])) == []  # unsure: not pooled
    assert sm.pooled_goals(np.array([[0, 0.6, 0.4], [0, 0.55, 0.45], [1, 0, 0]])) == [(0, 1)]


def test_a_seed_summary_groups_episodes_by_goal():
    goal = np.array([0, 0, 1, 2])
    message = np.array([[1, 0, 0], [0.5, 0.5, 0], [0, 1, 0], [0, 0, 1]], float)
    nearest = np.array([0, 1, 1, 2])
    dist = np.array([0.1, 0.5, 0.05, 0.2])
    s = sm.seed_summary(message, goal, nearest, dist)
    assert s["p_message_given_goal"][0] == [0.75, 0.25, 0.0]
    assert s["p_nearest_given_goal"][0] == [0.5, 0.5, 0.0]
    assert s["target_reach_pct"] == pytest.approx(50.0)
    assert s["pooled_goals"] == []
