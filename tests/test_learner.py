"""The learner interface (`jaxmarl_pe.algos.learner`): MADDPG and DDPG behind it compute what they did before."""
from __future__ import annotations

import numpy as np
import pytest

import learner_pin


def test_short_run_is_pinned_bit_for_bit():
    """Every leaf of the final learners and of the outputs of `learner_pin`'s run, bit for bit against the file
    made before the interface, on the machine and compile that made it (elsewhere XLA's kernels round otherwise,
    and Adam turns rounding into visible steps, so no tolerance would be honest: the test skips, saying why)."""
    golden = np.load(learner_pin.PATH)
    if str(golden["__fingerprint__"]) != learner_pin.fingerprint():
        pytest.skip(f"pinned on {golden['__fingerprint__']}, this is {learner_pin.fingerprint()}")
    arrays = learner_pin.run_pin()
    assert sorted(arrays) == sorted(k for k in golden.files if k != "__fingerprint__")
    for name, value in arrays.items():
        np.testing.assert_array_equal(value, golden[name], err_msg=name)
