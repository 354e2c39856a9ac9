"""The one rule for tests of the C core: skip where the library is not built, fail where it must be."""

import os

import pytest

from pneutune.embedded import available


def require_library(precision: str = "double", *, module_level: bool = False) -> None:
    """Skip when the `precision` library is not built, except in CI (.ci/run sets PNEUTUNE_REQUIRE_C=1;
    CI=true counts too), where a missing library is a failure: a skipped suite would pass silently."""
    if available(precision):
        return
    why = f"the {precision} C core is not built: run `make -C embedded all` (make test does)"
    if os.environ.get("PNEUTUNE_REQUIRE_C") == "1" or os.environ.get("CI", "").lower() in ("1", "true"):
        pytest.fail(why + " — required here (PNEUTUNE_REQUIRE_C / CI)", pytrace=False)
    pytest.skip(why, allow_module_level=module_level)
