"""Ctrl-C is never lost: a SIGINT whose KeyboardInterrupt is swallowed by a callback (an
FMU logger called through ctypes, a weakref or GC callback: Python prints "Exception
ignored in ...") still stops the run after the trial in progress, with the completed
trials kept (the CI failure of a run of short trials that ignored one Ctrl-C)."""

from __future__ import annotations

import signal

import pytest
from linear_plants import ScalarDelayPlant
from test_experiment import config

from ilc_cosim.exceptions import RunInterrupted
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.master.interrupt import InterruptGuard


def _swallowed_sigint() -> None:
    """Deliver SIGINT to this process and swallow its KeyboardInterrupt, as a callback
    that cannot propagate exceptions does."""
    try:
        signal.raise_signal(signal.SIGINT)
    except KeyboardInterrupt:
        pass


class SwallowingPlant(ScalarDelayPlant):
    """Receives Ctrl-C in the middle of trial ``trial`` and swallows it."""

    def __init__(self, g: float, trial: int) -> None:
        super().__init__(g)
        self.at, self.trial, self.k = trial, 0, 0

    def reset(self) -> None:
        super().reset()
        self.trial += 1
        self.k = 0

    def step(self, u, dt) -> None:
        if self.trial == self.at and self.k == 10:
            _swallowed_sigint()
        self.k += 1
        super().step(u, dt)


def test_a_swallowed_ctrl_c_stops_the_run_after_the_trial_in_progress() -> None:
    with pytest.raises(RunInterrupted) as info:
        run_experiment(config(0.5, iterations=50), quiet=True, plant=SwallowingPlant(1.0, 3))
    (law,) = info.value.result.laws
    # trial 3 ran to its end (the interrupt was swallowed inside it), trial 4 never started
    assert len(law.metrics) == 3 and law.verdict.status == "interrupted"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_without_a_press_the_run_is_not_stopped() -> None:
    res = run_experiment(config(0.5, iterations=5), quiet=True, plant=ScalarDelayPlant(1.0))
    assert len(res.laws[0].metrics) == 5


def test_the_guard_keeps_the_immediate_interrupt_and_records_it() -> None:
    with InterruptGuard() as guard:
        guard.check()  # nothing pressed: no interrupt
        with pytest.raises(KeyboardInterrupt):  # raised where it lands, as before
            signal.raise_signal(signal.SIGINT)
        assert guard.pressed == 1
        with pytest.raises(KeyboardInterrupt):
            guard.check()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_an_application_handler_is_left_alone() -> None:
    seen = []
    previous = signal.signal(signal.SIGINT, lambda s, f: seen.append(s))
    try:
        with InterruptGuard() as guard:
            signal.raise_signal(signal.SIGINT)
            guard.check()  # not installed: the application's handler got the signal
        assert seen == [signal.SIGINT] and guard.pressed == 0
    finally:
        signal.signal(signal.SIGINT, previous)
