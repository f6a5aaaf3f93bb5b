"""DART simulations that produce `bayes_intent.data.Recording` data sets (see `sim.datasets`)."""
