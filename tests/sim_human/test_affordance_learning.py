"""Learning affordances from the simulated physics: effects depend on the object, and a
network that sees the object predicts fresh effects better than one that sees the action only.

One small set (2 people x 18 trials: every action on every shape and size once per person, in
different colours), shared by the tests through a module fixture; the network is judged
leave-one-person-out (new person, newly drawn objects). It still fails for the defects it
guards: if the physics stopped telling objects apart (every kind moving the same way, or mass
not limiting a lift) the crosstab and the mass checks fail, and if fitting or querying stopped
using the object's features the network with the size would predict the same as the action-only one. (The default network,
Action, Shape, Size, Colour -> Effect, has 72 parent configurations per action and needs about
150 trials to beat the action alone; its fit and queries are tested exactly in
tests/affordance, so this file keeps to one feature and 36 trials, about 35 s of CPU.)
"""

import numpy as np
import pandas as pd
import pytest

from bayes_intent.affordance import DEFAULT_STATES, AffordanceNetwork
from sim.datasets import affordances


@pytest.fixture(scope="module")
def data():
    return affordances(n_people=2, n_trials=18, random_state=0, progress=False)


def test_one_action_does_different_things_to_different_objects(data):
    table = data.table
    for action in ("grasp", "push"):
        rows = table[table["Action"] == action]
        p = pd.crosstab([rows["Shape"], rows["Size"]], rows["Effect"], normalize="index")
        assert p.drop_duplicates().shape[0] > 1, p
    # the palm's bounded force (sim.human.affordance_data.HAND_FORCE) lifts light objects only
    mass = np.array([r.meta["objects"][0]["mass"] for r in data.recordings])
    grasp = (table["Action"] == "grasp").to_numpy()
    lifted = (table["Effect"] == "lifted").to_numpy()
    assert lifted[grasp & (mass < 0.3)].all() and grasp[mass < 0.3].any()
    assert not lifted[grasp & (mass > 1.0)].any() and grasp[mass > 1.0].any()
    assert not lifted[~grasp].any()  # only a grasp lifts


def _predict(net, test, evidence):
    out = []
    for _, row in test.iterrows():
        p = net.query("Effect", evidence={c: row[c] for c in evidence}).values
        out.append(str(net.states_["Effect"][int(np.argmax(p))]))
    return np.array(out)


def test_a_network_with_the_object_predicts_fresh_effects_better(data):
    # leave one person out: a new person acting on newly drawn objects
    table = data.table
    person = table.index.get_level_values("person").to_numpy()
    states = {k: list(v) for k, v in DEFAULT_STATES.items() if k in ("Action", "Size", "Effect")}
    hits_size, hits_action, grasp = [], [], []
    for p in (0, 1):
        train, test = table[person != p], table[person == p]
        with_size = AffordanceNetwork([("Action", "Effect"), ("Size", "Effect")], states)
        action_only = AffordanceNetwork(
            [("Action", "Effect")], {k: states[k] for k in ("Action", "Effect")}
        )
        with_size.fit(train[["Action", "Size", "Effect"]])
        action_only.fit(train[["Action", "Effect"]])
        truth = test["Effect"].astype(str).to_numpy()
        hits_size += list(_predict(with_size, test, ["Action", "Size"]) == truth)
        hits_action += list(_predict(action_only, test, ["Action"]) == truth)
        grasp += list(test["Action"] == "grasp")
    hits_size, hits_action, grasp = map(np.array, (hits_size, hits_action, grasp))
    # A grasped large object is too heavy to lift: knowing the size turns those predictions
    # from "lifted" to "not moved" (seed 0: 11 of 12 held-out grasps right against 7; 31 of 36
    # trials against 29). Were the size ignored, both networks would predict alike.
    assert hits_size[grasp].mean() >= hits_action[grasp].mean() + 0.25
    assert hits_size.mean() > hits_action.mean()
