"""Shared pytest fixtures."""
from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def fault_fmu():
    """Path of the fault-injection plant FMU (tests/_fault_fmu.py), built once per session."""
    from _fault_fmu import fault_fmu as build_fault_fmu

    return build_fault_fmu()
