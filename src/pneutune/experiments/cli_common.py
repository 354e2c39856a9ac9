"""What the experiments room's commands share: the check that an output directory is writable."""

from __future__ import annotations

from pathlib import Path


def _writable_dir(out: Path) -> Path:
    """`out`, created if need be; OSError naming --out when this process cannot write a file into it."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".pneutune-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise OSError(f"cannot write to --out {out}: {exc.strerror or exc}") from None
    return out
