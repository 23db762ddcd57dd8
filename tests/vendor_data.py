"""Where the tests find the vendor's reference data (``../shared/vendor/px_omnisharing``), and small helpers.

The folder is never part of the repository: a test that needs it skips, saying why, where it is absent.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
VENDOR = REPO.parent / "shared" / "vendor" / "px_omnisharing"


def vendor_path(*parts: str) -> Path:
    """``VENDOR / parts``; skips the calling test where that path does not exist."""
    p = VENDOR.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"vendor reference data not available at {p}")
    return p


def rot_angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """(n,) rotation angle of Ra^T Rb for (n, 3, 3) stacks, degrees."""
    M = np.einsum("nji,njk->nik", Ra, Rb)
    c = (np.trace(M, axis1=1, axis2=2) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))
