"""``python -m trip_exp.report``: Tables I and II, claims and figures from a store's runs."""

import sys

from .build import main

if __name__ == "__main__":
    sys.exit(main())
