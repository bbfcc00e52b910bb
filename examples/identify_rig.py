"""Identify a rig's model from a log: the log made by the tests' independent rig
(tests/rig_log.py: friction, an offset, 4096-count encoders at 1 kHz, 40 s), then
``flexjoint identify`` on it.

Run: ``python examples/identify_rig.py --out results/identified``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from rig_log import make_log, write_log  # noqa: E402

from flexjoint import cli  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    out = parser.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    write_log(out / "rig.csv", make_log(duration=40.0))
    return cli.main(["identify", str(out / "rig.csv"), "--out", str(out)])


if __name__ == "__main__":
    raise SystemExit(main())
