"""Write embedded/src/pt_config_fields.h from the Python table of the self-tuner's settings.

    .venv/bin/python embedded/tools/gen_config_fields.py           # (re)write the header
    .venv/bin/python embedded/tools/gen_config_fields.py --check   # exit 1 if the committed header is stale

The table is `pneutune.embedded.config_fields` (one row per number pt_ffi_str_init takes: its name, the
pt_str_config member it sets, its C type); the header holds its X_ / FL_ enums and the X-macros pt_ffi.c unpacks
x[] and flags[] with, so a setting is added in one place (issue 24).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pneutune.embedded.config_fields import HEADER_PATH, c_header

EMBEDDED = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    """Write (or with --check, compare) the header; 0 when it is current."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare with the committed header instead of writing")
    args = ap.parse_args(argv)
    path = EMBEDDED / HEADER_PATH
    text = c_header()
    if args.check:
        if not path.is_file() or path.read_text() != text:
            print(f"{path} is stale: run .venv/bin/python embedded/tools/gen_config_fields.py", file=sys.stderr)
            return 1
        print(f"{path}: current")
        return 0
    path.write_text(text)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
