"""The default insertion penalty of TaskRecognizer on simulated peg-in-hole trials."""

from __future__ import annotations

import warnings

import numpy as np

from bayes_intent.evaluation import sequence_accuracy
from bayes_intent.features import force_translation
from bayes_intent.recognize import TaskRecognizer


def test_auto_penalty_recognizes_the_sub_task_sequence_better_than_none(peg_small):
    recs, _ = peg_small
    xs = [force_translation(r)[::2] for r in recs]
    ys = [np.asarray(r.labels).astype(str)[::2] for r in recs]
    users = np.array([r.meta["user"] for r in recs])
    truth, auto, zero = [], [], []
    # leave one user out: 4 training trials, 2 test trials per fold
    for u in np.unique(users):
        tr, te = np.flatnonzero(users != u), np.flatnonzero(users == u)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # variance floors on short segments
            rec = TaskRecognizer(n_states=7, random_state=0)
            rec.fit([xs[i] for i in tr], [ys[i] for i in tr])
        assert rec.insertion_penalty_ < 0
        truth += [ys[i] for i in te]
        auto += [rec.predict(xs[i]) for i in te]
        rec.insertion_penalty = 0.0  # the same units, decoded without a penalty
        zero += [rec.predict(xs[i]) for i in te]
    # seed 3: the chosen penalties get all 6 sequences right, 0 gets 5 (3 while the free
    # network still let silence in between the units, where it could only be an insertion)
    assert sequence_accuracy(truth, auto) >= 5 / 6
    assert sequence_accuracy(truth, auto) > sequence_accuracy(truth, zero)
