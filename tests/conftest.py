"""Shared fixture: the controller FMU, built once per test session (cosim.fmu.build_fmu)."""
import pytest


@pytest.fixture(scope="session")
def fmu_file():
    from cosim.fmu import build_fmu
    return build_fmu()
