import time

import pytest

from nerffeat_lite.inference.timing import StepTimer


def test_steps_add_up_and_the_total_covers_them():
    timer = StepTimer("pnp", "depth")
    for _ in range(3):
        with timer("pnp"):
            time.sleep(0.01)
    seconds = timer.finish()
    assert seconds["depth"] == 0.0  # declared, never run
    assert seconds["pnp"] >= 0.03
    assert seconds["total"] >= seconds["pnp"]


def test_a_failing_step_is_still_timed():
    timer = StepTimer()
    with pytest.raises(RuntimeError), timer("solve"):
        time.sleep(0.005)
        raise RuntimeError("no pose")
    assert timer.seconds["solve"] >= 0.005
