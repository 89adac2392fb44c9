"""Where the shared reference data lies: ``shared/`` beside the checkout (as for CI's clean clone)."""

from pathlib import Path

SHARED = Path(__file__).resolve().parents[2] / "shared"
