import numpy as np
import pandas as pd

from bayes_intent.affordance import DEFAULT_STATES, AffordanceNetwork
from sim.datasets import affordances


def _predict(net, table, evidence):
    out = []
    for _, row in table.iterrows():
        p = net.query("Effect", evidence={c: row[c] for c in evidence})
        out.append(str(p["Effect"].values[int(np.argmax(p.values))]))
    return np.array(out)


def test_objects_respond_differently_and_a_fitted_network_anticipates_fresh_effects():
    # The design's 72 cells twice (two people), then a fresh set of the first 36 cells from
    # another seed (new people, new objects of the same kinds). The default network has 72
    # parent configurations per action, so it needs about two trials per cell to beat the
    # marginal; at one per cell it overfits. (About 180 simulated trials: the slowest test
    # here, 2-4 minutes on two shared cores.)
    train = affordances(n_people=2, n_trials=72, random_state=0, progress=False).table
    test = affordances(n_people=1, n_trials=36, random_state=1, progress=False).table
    # The same action does different things to different objects: the empirical
    # p(Effect | Action, Size, Colour) differs between object kinds, for every action.
    for action in ("tap", "grasp", "push"):
        rows = train[train["Action"] == action]
        p = pd.crosstab([rows["Size"], rows["Colour"]], rows["Effect"], normalize="index")
        assert p.drop_duplicates().shape[0] > 1, p
    # A light object is lifted, a heavy one (red metal, large) mostly is not.
    grasp = train[train["Action"] == "grasp"]
    light = grasp[(grasp["Colour"] == "white") & (grasp["Size"] == "small")]["Effect"]
    heavy = grasp[(grasp["Colour"] == "red") & (grasp["Size"] == "large")]["Effect"]
    assert (light == "lifted").all() and (heavy == "lifted").mean() < 0.5
    full = AffordanceNetwork().fit(train)
    marginal = AffordanceNetwork([("Action", "Effect")]).fit(train[["Action", "Effect"]])
    truth = test["Effect"].astype(str).to_numpy()
    acc_full = np.mean(_predict(full, test, list(DEFAULT_STATES)[:4]) == truth)
    acc_marg = np.mean(_predict(marginal, test, ["Action"]) == truth)
    # 0.917 against 0.833 with these seeds
    assert acc_full > acc_marg + 0.05, (acc_full, acc_marg)
