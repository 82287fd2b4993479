"""udv soak's check of the rogues on the supervisor's request topics: episodes and their reports."""

from udv_supervisor.soak import MIN_WALL_S, REPORT_GRACE_S, RogueEvent, rogue_episodes, unreported

STEER, WALK = "/udv/steering_ctrl/slider_cmd", "/udv/walking_ctrl/slider_cmd"


def test_overlapping_rogues_of_one_topic_are_one_episode_with_their_wall_time():
    # Session 18's soak, mission 6: two overlapping second_controller windows, one report.
    rogues = (RogueEvent("second_controller", 9.63, 0.312), RogueEvent("second_controller", 9.575, 0.305),
              RogueEvent("rogue_request", 9.7, 0.2),  # another topic: its own episode
              RogueEvent("second_controller", 9.942, 0.2),
              RogueEvent("rogue_voltage", 9.6, 0.5), RogueEvent("kill_controller", 9.0, 0.01),  # not request topics
              RogueEvent("rogue_request", 28.0, 1.0))  # never played (the run ended): no episode
    # (wall created, wall destroyed, simulation time created, destroyed): each there for its window
    # and MIN_WALL_S of wall time, so the second controller's first two overlap up to 10.1 s.
    played = {0: (100.05, 100.35, 9.63, 10.10), 1: (100.0, 100.3, 9.575, 10.05), 2: (100.1, 100.4, 9.7, 10.2),
              3: (100.35, 100.65, 10.10, 10.6), 4: (100.0, 101.0, 9.6, 12.0)}
    eps = rogue_episodes(rogues, played)
    assert [(t, round(a, 3), round(b, 3), round(w, 3)) for t, a, b, w in eps] == [
        (WALK, 9.575, 10.1, 0.35), (STEER, 9.7, 10.2, 0.3), (WALK, 10.1, 10.6, 0.3)]
    assert rogue_episodes(rogues, {}) == []


def test_an_episode_is_reported_by_a_report_on_its_topic_within_the_grace():
    long = MIN_WALL_S + 0.01
    eps = [(WALK, 10.0, 10.5, long), (STEER, 12.0, 12.3, long), (WALK, 20.0, 20.4, long), (STEER, 29.5, 29.7, long),
           (STEER, 25.0, 25.2, MIN_WALL_S - 0.01)]  # there too briefly for the looks: not judged
    reports = [(10.2, WALK),  # inside
               (12.3 + REPORT_GRACE_S - 0.01, STEER),  # late, within the grace
               (20.2, STEER), (19.9, WALK), (20.4 + REPORT_GRACE_S + 0.01, WALK)]  # wrong topic, early, late
    missing, judged = unreported(eps, reports, last_s=29.8)
    assert missing == [(WALK, 20.0, 20.4, long)]
    assert judged == 3  # the last STEER's grace reaches past the run's end; the short one: not judged
    assert unreported(eps[:1], [], 11.0) == ([eps[0]], 1)
    assert unreported(eps[:1], [], 10.9) == ([], 0)  # a run that ended before the grace: not judged
