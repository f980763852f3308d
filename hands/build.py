"""Build and ship the pre-shape tables: ``python -m multigrasp.hands.build [name ...]``.

Builds every shipped profile (or the named ones) and writes its table to
``hands/cache/<name>-<key>.npz``, the key a hash of the profile's content and the search's
settings (``Hand.table_key``); stale tables of the same profiles are removed. ``Hand`` loads a
table whose key matches and builds it otherwise (the same result, only slower).
"""

from __future__ import annotations

import argparse
import time

from .hand import CACHE_DIR, Hand
from .profile import load_profile, shipped_profiles


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m multigrasp.hands.build", description=__doc__)
    ap.add_argument("names", nargs="*", help="profiles to build (default: every shipped one)")
    args = ap.parse_args(argv)
    for name in args.names or shipped_profiles():
        t = time.perf_counter()
        hand = Hand(load_profile(name), use_cache=False)
        path = hand.save_table()
        for old in CACHE_DIR.glob(f"{name}-*.npz"):
            if old != path:
                old.unlink()
        print(f"{name}: {path.name} built in {time.perf_counter() - t:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
