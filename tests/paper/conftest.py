"""tests/paper: slow paper-reproduction runs. Everything here is marked `slow`, so `make test`
runs it in its own step after the fast suite."""

import pytest


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if "tests/paper/" in str(item.fspath):
            item.add_marker(pytest.mark.slow)
