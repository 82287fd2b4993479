"""udv soak's check of the rogues on the supervisor's request topics: episodes and their reports."""

from udv_supervisor.soak import REPORT_GRACE_S, RogueEvent, rogue_episodes, unreported

STEER, WALK = "/udv/steering_ctrl/slider_cmd", "/udv/walking_ctrl/slider_cmd"


def test_overlapping_windows_of_one_topic_are_one_episode():
    # Session 18's soak, mission 6: two overlapping second_controller windows, one report.
    rogues = (RogueEvent("second_controller", 9.63, 0.312), RogueEvent("second_controller", 9.575, 0.305),
              RogueEvent("rogue_request", 9.7, 0.2),  # another topic: its own episode
              RogueEvent("second_controller", 9.942, 0.2),  # starts as the merged one ends: not overlapping
              RogueEvent("rogue_voltage", 9.6, 0.5), RogueEvent("kill_controller", 9.0, 0.01))  # not request topics
    eps = rogue_episodes(rogues)
    assert [(t, round(a, 3), round(b, 3)) for t, a, b in eps] == [
        (WALK, 9.575, 9.942), (STEER, 9.7, 9.9), (WALK, 9.942, 10.142)]
    assert rogue_episodes(()) == []


def test_an_episode_is_reported_by_a_report_on_its_topic_within_the_grace():
    eps = [(WALK, 10.0, 10.5), (STEER, 12.0, 12.3), (WALK, 20.0, 20.4), (STEER, 29.5, 29.7)]
    reports = [(10.2, WALK),  # inside
               (12.3 + REPORT_GRACE_S - 0.01, STEER),  # late, within the grace
               (20.2, STEER), (19.9, WALK), (20.4 + REPORT_GRACE_S + 0.01, WALK)]  # wrong topic, early, late
    missing, judged = unreported(eps, reports, last_s=29.8)
    assert missing == [(WALK, 20.0, 20.4)]
    assert judged == 3  # the last one's grace reaches past the run's end: not judged
    assert unreported(eps[:1], [], 11.0) == ([(WALK, 10.0, 10.5)], 1)
    assert unreported(eps[:1], [], 10.9) == ([], 0)  # a run that ended before the grace: not judged
