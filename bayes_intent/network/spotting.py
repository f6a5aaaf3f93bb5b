"""The gesture spotting network: gesture units and a filler in one loop.

The filler absorbs the motion between gestures: Lee & Kim's threshold model built from the
gesture units themselves (:meth:`bayes_intent.network.ThresholdModel.as_unit`, needing no
non-gesture data), or a GMM or HMM garbage model trained on non-gesture frames
(:mod:`bayes_intent.network.garbage`). The recognizer that trains both and spots gestures in
streams is `bayes_intent.recognize.GestureSpotter`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bayes_intent.network.graph import WordNetwork

__all__ = ["spotting_network"]


def spotting_network(
    gestures: Sequence[str], filler: str | None = None, filler_log_weight: float = 0.0
) -> WordNetwork:
    """A loop over the gestures and an optional filler: one or more of them in any order.

    The filler never follows itself directly (it loops inside its own states), so a weight
    on entering it cannot be collected once per frame.

    Parameters
    ----------
    gestures : sequence of str
    filler : str, optional
        Name of the filler (garbage or threshold) unit.
    filler_log_weight : float, default 0
        Log weight on every entry into the filler (negative values make it harder to reject,
        i.e. favour gestures). Scaled by the decoder's ``grammar_scale``.

    Returns
    -------
    WordNetwork
    """
    names = [str(g) for g in gestures]
    if not names:
        raise ValueError("`gestures` must name at least one gesture unit")
    if not np.isfinite(filler_log_weight):
        raise ValueError(f"`filler_log_weight` must be finite; got {filler_log_weight!r}")
    net = WordNetwork()
    net.start = net.add_node(None)
    hub_in = net.add_node(None)  # before a unit
    hub_out = net.add_node(None)  # after a unit
    net.end = net.add_node(None)
    net.add_arc(net.start, hub_in)
    net.add_arc(hub_out, hub_in)
    net.add_arc(hub_out, net.end)
    nodes = [net.add_node(name) for name in names]
    for node in nodes:
        net.add_arc(hub_in, node)
        net.add_arc(node, hub_out)
    if filler is not None:
        node = net.add_node(filler)
        after = net.add_node(None)  # after the filler: a gesture or the end, not the filler
        net.add_arc(hub_in, node, filler_log_weight)
        net.add_arc(node, after)
        net.add_arc(after, net.end)
        for g in nodes:
            net.add_arc(after, g)
    return net
