"""Temporary A/B switch (SA_GEO_LEAN=0: the previous code paths)."""

import os

LEAN = {"on": os.environ.get("SA_GEO_LEAN", "1") != "0"}
