"""Test-suite configuration: ``@pytest.mark.slow`` tests (long studies, whole real-data runs) run
only when asked for (``-m slow``)."""

import pytest


def pytest_collection_modifyitems(config, items):
    if "slow" in (config.getoption("-m") or ""):
        return
    skip = pytest.mark.skip(reason="long study or real-data run: `python -m pytest -m slow`")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
