import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# One numba cache inside the build tree for every test process (make test sets it too).
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / "build" / "numba_cache"))
