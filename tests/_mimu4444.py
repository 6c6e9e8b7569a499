"""Where the MIMU4444 recordings are: the one shipped in data/, and the other five in
../shared/data/mimu4444 beside the checkout (or $GFIMU_MIMU4444_DIR) when present."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data" / "mimu4444"
SHARED = Path(os.environ.get("GFIMU_MIMU4444_DIR", ROOT.parent / "shared" / "data" / "mimu4444"))
HAVE_SHARED = all((SHARED / f"exp_{k}.bin").is_file() for k in range(1, 7))
