"""Speed and memory benchmarks for bayes_intent (not part of the installed package)."""
