"""Zone alerts scored against true zone entries (``score_zone_alerts``)."""

from __future__ import annotations

from thermokit.apps.panotherm.demo._evaluate import ALERT_MATCH_WINDOW_S, score_zone_alerts


def test_each_entry_matches_one_alert_of_its_zone() -> None:
    entries = [(4.78, "right"), (6.44, "left")]
    alerts = [(3.64, "left"), (4.90, "right"), (5.10, "right"), (6.50, "left"), (9.9, "right")]
    got = score_zone_alerts(alerts, entries)
    # 4.90 and 6.50 match; 5.10 is a second alert for the same entry, 3.64 and 9.9 match none
    assert got == {"alerts": 5, "entries": 2, "found": 2, "false": 3}


def test_the_zone_must_agree_and_the_window_holds() -> None:
    assert score_zone_alerts([(1.0, "left")], [(1.0, "right")])["found"] == 0
    late = 1.0 + ALERT_MATCH_WINDOW_S + 0.01
    assert score_zone_alerts([(late, "left")], [(1.0, "left")])["found"] == 0
    assert score_zone_alerts([(late, "left")], [(1.0, "left")], window_s=2.0)["found"] == 1


def test_closest_pairs_are_matched_first() -> None:
    # alert 1.5 is within the window of both entries; matched to 1.0 first it would leave
    # alert 0.9 without a partner — the closest pairs (0.9–1.0, 1.5–1.6) go first
    entries = [(1.0, "z"), (1.6, "z")]
    alerts = [(0.9, "z"), (1.5, "z")]
    assert score_zone_alerts(alerts, entries)["found"] == 2
    assert score_zone_alerts([], entries) == {"alerts": 0, "entries": 2, "found": 0, "false": 0}
