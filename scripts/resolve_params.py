#!/usr/bin/env python3
"""Print a profile with its overlays resolved: a full params file that ``dvc repro`` can read.

A profile (``configs/*.yaml``) names its base on its first key and holds only its differences
(``dill_cli.config.loader``); DVC reads ``params.yaml`` as it is, so a run of a profile under DVC
writes the resolved file first:

    python scripts/resolve_params.py configs/paper.yaml > params.yaml
"""

from __future__ import annotations

import sys

import yaml

from dill_cli.config import read_params
from dill_cli.errors import DillError


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python scripts/resolve_params.py PROFILE.yaml", file=sys.stderr)
        return 2
    try:
        params = read_params(argv[0])
    except DillError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    yaml.safe_dump(params, sys.stdout, sort_keys=False)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
