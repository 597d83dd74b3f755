"""The membership-function tuner and the tuned preset."""

import numpy as np
import pytest

from truck_env.fuzzy import FuzzyController
from truck_env.training.fuzzy_cmaes import Template, tune


@pytest.mark.parametrize("which", ["flc_t", "flc_c"])
def test_template_round_trips_the_breakpoints(which):
    c = FuzzyController.default(which)
    t = Template.from_fll(c.to_fll())
    n_terms = {"flc_t": 5 + 7 + 7, "flc_c": 7 + 7}[which]
    assert len(t.slots) == n_terms
    assert FuzzyController.from_fll(t.render(t.values)) == c
    # Points are re-sorted, so any proposal stays a valid engine.
    shuffled = t.values.copy()
    shuffled[:3] = shuffled[:3][::-1]
    FuzzyController.from_fll(t.render(shuffled))


def test_tune_never_returns_worse_than_its_start():
    r = tune(iterations=1, episodes=20, train_seed=5, log=lambda *_: None)
    assert 0.0 <= r["start"] <= r["best"] <= 2.0
    t = FuzzyController.from_fll(r["flc_t"])
    c = FuzzyController.from_fll(r["flc_c"])
    # The rules are the paper's, untouched.
    assert t.rules == FuzzyController.default("flc_t").rules
    assert c.rules == FuzzyController.default("flc_c").rules


def test_tuned_preset_keeps_the_papers_rules_and_differs_in_shapes():
    hand_t, tuned_t = (FuzzyController.default("flc_t", p) for p in ("hand", "tuned"))
    hand_c, tuned_c = (FuzzyController.default("flc_c", p) for p in ("hand", "tuned"))
    assert tuned_t.rules == hand_t.rules and tuned_c.rules == hand_c.rules
    assert tuned_t.input_ranges == hand_t.input_ranges
    assert (tuned_t != hand_t) or (tuned_c != hand_c)
    x = np.linspace(-100, 100, 11)
    assert np.all(np.abs(tuned_t.infer(x=x, alpha=0.0)) <= 30)
    with pytest.raises(ValueError, match="preset"):
        FuzzyController.default("flc_t", "best")
