"""The fault load test: real central processes SIGKILLed and restarted, a cut link."""

from __future__ import annotations

import pytest

pytest.importorskip("sqlalchemy")

from thermokit import InvalidInputError
from thermokit.apps.central import run_loadtest


def test_small_loadtest_loses_and_doubles_nothing(tmp_path):
    r = run_loadtest(
        nodes=2, rate_hz=20.0, duration_s=4.0, kill_central=1, down_s=0.3, cut_s=1.0,
        events_hz=4.0, work_dir=tmp_path,
    )  # fmt: skip
    assert r["events_sent"] > 0 and r["messages_sent"] > 100
    assert r["events_stored"] == r["events_sent"]
    assert (r["lost"], r["duplicates"], r["unexpected"], r["messages_lost"]) == (0, 0, 0, 0)
    assert r["backlog_drained"] and r["central_exit_code"] == 0
    assert r["central_kills"] == 1 and len(r["outages_s"]) == 1
    assert (tmp_path / "loadtest.json").exists()


def test_loadtest_arguments():
    with pytest.raises(InvalidInputError, match="--nodes"):
        run_loadtest(nodes=0)
    with pytest.raises(InvalidInputError, match="--kill-central"):
        run_loadtest(kill_central=-1)


@pytest.mark.slow
def test_issue_loadtest_16_nodes_5_minutes(tmp_path):
    r = run_loadtest(nodes=16, rate_hz=30.0, duration_s=300.0, kill_central=5, cut_s=60.0,
                     work_dir=tmp_path)  # fmt: skip
    assert (r["lost"], r["duplicates"]) == (0, 0)
    assert r["backlog_drained"]
