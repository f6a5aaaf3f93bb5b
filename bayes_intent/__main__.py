"""``python -m bayes_intent``: the command line."""

import sys

from bayes_intent.cli import main

sys.exit(main())
