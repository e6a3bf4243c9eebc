"""The harness of the controller-FMU tests (tests/helpers/fmu_helpers.py: one FMU2Slave instance with
its log captured) sees what the FMU reports: status codes, log lines."""
from __future__ import annotations

from fmu_helpers import Controller  # noqa: F401  (the harness the tests below check)


def test_harness_sees_error_status_and_log_message(fmu_file):
    """Contract of the harness: an FMI error comes back as status 3 with the FMU's log line."""
    with Controller(fmu_file, initialize=False) as c:
        status = c.status(c.slave.setReal, [c.vars["Ts"].valueReference], [-1.0])
        assert status == 3
        assert "Ts" in c.log_text(3)

