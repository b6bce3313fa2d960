"""Shared pytest fixtures."""
from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def fault_fmu():
    """Path of the fault-injection plant FMU (tests/_fault_fmu.py), built once per session."""
    from _fault_fmu import fault_fmu as build_fault_fmu

    return build_fault_fmu()


@pytest.fixture(scope="session", autouse=True)
def braking_cache(tmp_path_factory):
    """filter.braking = "auto" caches what it measures: in the session's temporary folder, so that
    no test writes to the user's ~/.cache, and the runs of one session share the measurements."""
    import os

    old = os.environ.get("LVCA_CACHE_DIR")
    os.environ["LVCA_CACHE_DIR"] = str(tmp_path_factory.mktemp("braking-cache"))
    yield
    if old is None:
        os.environ.pop("LVCA_CACHE_DIR", None)
    else:
        os.environ["LVCA_CACHE_DIR"] = old


@pytest.fixture(scope="session")
def build_memo_dir(tmp_path_factory):
    """The session's folder of kept FMU builds (tests/_build_memo.py): each distinct FMU is
    compiled once per session by the tests that use it."""
    return tmp_path_factory.mktemp("build-memo")
