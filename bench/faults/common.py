"""Settings shared by the fault campaigns: where the repository and the sample bag are, and the
CI shares of each campaign. (The injecting node and its checks are
``quad_mpc.testing.faults``.)"""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SAMPLE_BAG = REPO / "bags" / "sample"
#: CI shares of the campaigns (bench/reliability.py --full: 1000 / 100 / 100 + 20 / 50 / 1000 /
#: 10,000 + 5000).
CI = {"malformed": 100, "dropouts": 5, "clean_stops": 3, "kills": 2, "sigint": 4,
      "corrupt_bags": 100, "interrupts": 3, "replay_interrupts": 4, "early_interrupts": 3,
      "stamps": 1000, "flood": 5000}
