"""Regenerate tests/data/mms_full_generated.json and mms_transient_generated.json, the sympy
work of tests/mms_full.py and tests/mms_transient.py.

Run after any edit of tests/mms_full.py (the cache is keyed by a hash of that file):

    PYTHONPATH=. python tests/data/make_mms_full.py
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.mms_full import write_cache  # noqa: E402
from tests.mms_transient import write_cache as write_transient_cache  # noqa: E402

if __name__ == "__main__":
    print(f"wrote {write_cache()}")
    print(f"wrote {write_transient_cache()}")
