"""The health judge (shared.watchdog): silent, stalled, alive; a hung router; once per process."""

from __future__ import annotations

from shared.schemas import Health
from shared.watchdog import ROUTER, HealthWatch, Watchdog, WatchdogSettings

SETTINGS = WatchdogSettings(health_timeout_s=1.0, router_timeout_s=1.5, stall_s=1.5, min_stalled_inputs=3,
                            first_health_s=10.0, reconnect_grace_s=3.0)


def health(seq: int, progress: int, inputs: int, service: str = "tracker", state: str = "running") -> Health:
    return Health(stamp_ns=seq, seq=seq, service=service, state=state, frames_in=0, frames_out=0, dropped=0,
                  rejected=0, progress=progress, inputs=inputs)


def feed(watch: HealthWatch, start_s: float, end_s: float, progress, inputs, seq0: int = 1,
         period: float = 0.25) -> int:
    """Health every ``period`` from ``start_s`` to ``end_s``; progress/inputs are functions of time."""
    seq, t = seq0, start_s
    while t <= end_s + 1e-9:
        watch.on_health(health(seq, progress(t), inputs(t)), t)
        seq, t = seq + 1, t + period
    return seq


def test_starting_until_the_first_health_then_silent_after_first_health_s() -> None:
    watch = HealthWatch(SETTINGS, started_s=0.0)
    assert watch.assess(9.0).status == "starting"
    assert watch.assess(10.5).status == "silent"


def test_health_that_stops_makes_it_silent_after_the_timeout() -> None:
    watch = HealthWatch(SETTINGS, 0.0)
    feed(watch, 0.0, 5.0, lambda t: int(t * 30), lambda t: int(t * 30))
    assert watch.assess(5.9).status == "alive"
    verdict = watch.assess(6.1)
    assert verdict.status == "silent" and "no Health for 1.1 s" in verdict.detail


def test_progress_stuck_while_inputs_arrive_is_a_stall() -> None:
    watch = HealthWatch(SETTINGS, 0.0)
    feed(watch, 0.0, 6.0, lambda t: int(min(t, 3.0) * 30), lambda t: int(t * 30))   # loop hangs at 3 s
    assert watch.assess(4.4).status == "alive"
    verdict = watch.assess(6.0)
    assert verdict.status == "stalled" and "progress stuck at 90" in verdict.detail and verdict.hung


def test_progress_stuck_without_inputs_is_an_idle_service_not_a_stall() -> None:
    watch = HealthWatch(SETTINGS, 0.0)
    feed(watch, 0.0, 10.0, lambda t: int(min(t, 3.0) * 30), lambda t: int(min(t, 3.0) * 30) + (t > 5))
    assert watch.assess(10.0).status == "alive"     # one stray input is not a flow


def test_a_new_process_under_the_same_name_restarts_the_progress_clock() -> None:
    watch = HealthWatch(SETTINGS, 0.0)
    feed(watch, 0.0, 2.0, lambda t: 100, lambda t: int(t * 30), seq0=50)
    feed(watch, 2.25, 3.0, lambda t: 100, lambda t: int(t * 30), seq0=1)            # seq went back
    assert watch.assess(3.0).status == "alive"


def test_stopping_is_reported_as_such() -> None:
    watch = HealthWatch(SETTINGS, 0.0)
    watch.on_health(health(1, 1, 1, state="stopping"), 0.1)
    assert watch.assess(5.0).status == "stopping" and not watch.assess(5.0).hung


def test_watchdog_names_each_hung_process_once_and_again_after_its_restart() -> None:
    dog = Watchdog(SETTINGS)
    for name in ("tracker", "motion"):
        dog.started(name, 0.0)
    for t in (0.25, 0.5, 0.75, 1.0, 1.25):
        dog.on_health(health(int(t * 4), int(t * 40), int(t * 40), "motion"), t)
        dog.on_health(health(int(t * 4), int(t * 40), int(t * 40), "tracker"), t)
    for t in (1.5, 1.75, 2.0, 2.25, 2.5):
        dog.on_health(health(int(t * 4), int(t * 40), int(t * 40), "motion"), t)
    hung = dog.hung(2.5, running=("tracker", "motion"))
    assert [name for name, _ in hung] == ["tracker"] and "no Health" in hung[0][1]
    assert dog.hung(2.6, running=("tracker", "motion")) == []           # already being restarted
    dog.started("tracker", 3.0)
    assert dog.assess("tracker", 3.1).status == "starting"
    assert dog.hung(3.1, running=("tracker",)) == []


def test_every_service_silent_at_once_is_the_router_and_its_restart_gives_them_time() -> None:
    dog = Watchdog(SETTINGS)
    for name in ("tracker", "motion", "reid"):
        dog.started(name, 0.0)
    for t in (0.25, 0.5, 0.75, 1.0):
        for name in ("tracker", "motion", "reid"):
            dog.on_health(health(int(t * 4), int(t * 40), int(t * 40), name), t)
    running = ("tracker", "motion", "reid")
    assert dog.hung(2.4, running) == []                                  # each one is silent, not blamed
    verdict = dog.hung(2.6, running)
    assert [name for name, _ in verdict] == [ROUTER] and "for 1.6 s" in verdict[0][1]
    assert dog.hung(2.7, running) == []                                  # nothing more until it is back
    dog.started(ROUTER, 2.8)
    assert dog.hung(10.0, running) == []                                 # waiting for Health to flow again
    for seq, t in enumerate((10.5, 11.0, 12.0, 13.0, 13.4), start=100):
        dog.on_health(health(seq, seq * 5, seq * 5, "motion"), t)
        dog.on_health(health(seq, seq * 5, seq * 5, "reid"), t)
        assert dog.hung(t, running) == []                                # grace: 3 s from the first one
    assert [name for name, _ in dog.hung(13.6, running)] == ["tracker"]  # it did not come back


def test_a_router_no_service_reconnects_to_is_restarted_again() -> None:
    dog = Watchdog(SETTINGS)
    dog.started("motion", 0.0)
    dog.started(ROUTER, 1.0)
    assert dog.hung(10.9, ("motion",)) == []
    assert [name for name, _ in dog.hung(11.1, ("motion",))] == [ROUTER]


def test_a_starved_watcher_pauses_judgement() -> None:
    dog = Watchdog(SETTINGS)
    for name in ("tracker", "motion"):
        dog.started(name, 0.0)
        dog.on_health(health(1, 1, 1, name), 0.5)
    dog.pause(2.0, 1.0)
    assert dog.hung(2.9, ("tracker", "motion")) == []
    assert [name for name, _ in dog.hung(4.5, ("tracker", "motion"))] == [ROUTER]


def test_one_service_is_never_taken_for_the_router() -> None:
    dog = Watchdog(SETTINGS)
    dog.started("motion", 0.0)
    dog.on_health(health(1, 1, 1, "motion"), 0.5)
    assert [name for name, _ in dog.hung(2.0, running=("motion",))] == ["motion"]


def test_a_long_step_the_service_announced_is_not_a_stall_until_its_allowance_is_spent() -> None:
    watch = HealthWatch(SETTINGS, 0.0)
    for seq, t in enumerate((0.0, 1.0, 2.0, 4.0, 6.0, 8.0, 10.0, 11.0), start=1):
        watch.on_health(Health(stamp_ns=seq, seq=seq, service="tracker", state="running", frames_in=0,
                               frames_out=0, dropped=0, rejected=0, progress=5, inputs=seq * 30,
                               allowance_s=10.0), t)
        assert watch.assess(t).status == ("stalled" if t > 10.0 else "alive"), t


def test_a_loop_that_never_turned_is_starting_and_gets_the_startup_limit() -> None:
    settings = SETTINGS.model_copy(update={"startup_stall_s": 6.0})
    watch = HealthWatch(settings, 0.0)
    feed(watch, 0.0, 5.0, lambda t: 0, lambda t: int(t * 30))       # set-up: inputs queue, no turn yet
    assert watch.assess(5.0).status == "alive"
    feed(watch, 5.25, 7.0, lambda t: 0, lambda t: int(t * 30), seq0=30)
    verdict = watch.assess(7.0)
    assert verdict.status == "stalled" and "progress stuck at 0" in verdict.detail


def test_many_services_silent_at_once_get_one_more_timeout_then_the_still_silent_ones_restart() -> None:
    """Three (many_silent_at_once) falling silent in one check while the bus works (sim's Health comes
    through): a starved machine, not three hangs. One more health_timeout_s; who is still silent then
    is restarted; who spoke again is not."""
    dog = Watchdog(SETTINGS)
    names = ("sim", "reid", "motion", "recorder")
    for name in names:
        dog.started(name, 0.0)
    seq = 0
    for t in (0.25, 0.5, 0.75, 1.0):
        for name in names:
            seq += 1
            dog.on_health(health(seq, seq, seq, name), t)
    for t in (1.25, 1.5, 1.75, 2.0, 2.1):
        seq += 1
        dog.on_health(health(seq, seq, seq, "sim"), t)
    assert dog.hung(2.1, names) == []                       # reid, motion, recorder: 1.1 s silent at once
    dog.on_health(health(seq + 1, seq + 1, seq + 1, "reid"), 2.5)    # reid was only starved
    for t in (2.25, 2.5, 2.75, 3.0, 3.2):
        seq += 1
        dog.on_health(health(seq, seq, seq, "sim"), t)
    assert sorted(name for name, _ in dog.hung(3.2, names)) == ["motion", "recorder"]


def test_two_services_silent_at_once_are_two_hangs() -> None:
    dog = Watchdog(SETTINGS)
    names = ("sim", "reid", "motion")
    for name in names:
        dog.started(name, 0.0)
        dog.on_health(health(1, 1, 1, name), 0.5)
    for seq, t in enumerate((1.0, 1.5, 1.75), start=2):
        dog.on_health(health(seq, seq, seq, "sim"), t)
    assert sorted(name for name, _ in dog.hung(1.75, names)) == ["motion", "reid"]
