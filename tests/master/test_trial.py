"""The trial runner's sampled-data loop against a hand-written one: error and error rate
(measured or backward difference), the law's input, the hold, the input limits and their
warning, failures, and the between-trial update it hands on."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ilc_cosim.exceptions import DivergenceError, FmuError
from ilc_cosim.learning import FixedGains, LearningLaw
from ilc_cosim.master.trial import InputLimitWarning, TrialRunner

DT = 0.1


class Mass:
    """x'' = u/m by explicit Euler, outputs (q, qd) or q only; counts its steps."""

    input_names = ("u",)

    def __init__(self, velocity: bool, fail_at: int | None = None, exc=FmuError,
                 limits=None) -> None:
        self.output_names = ("q", "qd") if velocity else ("q",)
        self.velocity = velocity
        self.fail_at, self.exc = fail_at, exc
        if limits is not None:
            self.input_limits = limits
        self.reset()

    def reset(self) -> None:
        self.q, self.qd, self.steps, self.applied = 0.0, 0.0, 0, []

    def read(self, out: np.ndarray) -> None:
        out[0] = self.q
        if self.velocity:
            out[1] = self.qd

    def step(self, u: np.ndarray, dt: float) -> None:
        if self.fail_at is not None and self.steps == self.fail_at:
            raise self.exc(f"doStep failed at step {self.steps}")
        self.applied.append(float(u[0]))
        self.q, self.qd = self.q + dt * self.qd, self.qd + dt * float(u[0]) / 2.0
        self.steps += 1

    def close(self) -> None:
        pass


def by_hand(kp: float, kd: float, velocity: bool, f: np.ndarray, r: np.ndarray,
            rd: np.ndarray, lo: float = -np.inf, hi: float = np.inf):
    """The master's convention written out: read, e = r - q, de (measured or backward
    difference with de_0 = 0), u = clip(f + kp e + kd de), hold u over the step."""
    q = qd = 0.0
    n = len(r)
    e, de, u, y = (np.zeros(n) for _ in range(4))
    for k in range(n):
        y[k] = q
        e[k] = r[k] - q
        if velocity:
            de[k] = rd[k] - qd
        elif k > 0:
            de[k] = (e[k] - e[k - 1]) / DT
        u[k] = min(max(f[k] + (kp * e[k] + kd * de[k]), lo), hi)
        if k < n - 1:
            q, qd = q + DT * qd, qd + DT * u[k] / 2.0
    return e, de, u, y


T = np.arange(6) * DT
R = np.sin(T)[:, None]
RD = np.cos(T)[:, None]
F = np.array([0.5, -0.25, 1.0, 0.0, 2.0, -1.0])[:, None]


@pytest.mark.parametrize("compiled", [True, False], ids=["C", "casadi"])
@pytest.mark.parametrize("velocity", [True, False], ids=["measured", "difference"])
def test_trial_loop_equals_the_convention_by_hand(velocity: bool, compiled: bool) -> None:
    plant = Mass(velocity)
    law = LearningLaw("pd", FixedGains(kp=3.0, kd=0.7), mode="current")
    runner = TrialRunner(plant, law, R, RD, DT, has_velocity=velocity, compiled=compiled)
    trial = runner.run(F, 4)
    e, de, u, y = by_hand(3.0, 0.7, velocity, F[:, 0], R[:, 0], RD[:, 0])
    assert trial.iteration == 4 and trial.failure is None
    np.testing.assert_array_equal(trial.e[:, 0], e)
    np.testing.assert_array_equal(trial.de[:, 0], de)
    np.testing.assert_array_equal(trial.y[:, 0], y)
    # the law's generated code vs the line above: the same three operations; exact
    np.testing.assert_array_equal(trial.u[:, 0], u)
    np.testing.assert_array_equal(trial.u_ff, F)
    np.testing.assert_array_equal(trial.kp, 3.0)
    np.testing.assert_array_equal(trial.kd, 0.7)
    # N steps for N + 1 samples: u(t_N) is recorded, never applied
    assert plant.steps == len(T) - 1 and plant.applied == list(u[:-1])
    # the result owns its arrays: the next trial does not change it
    keep = trial.u.copy()
    runner.run(np.zeros_like(F), 5)
    np.testing.assert_array_equal(trial.u, keep)
    assert runner.native is False


def test_input_limits_clip_count_and_warn_once() -> None:
    lo, hi = np.array([-0.2]), np.array([0.3])
    plant = Mass(True, limits=(lo, hi))
    law = LearningLaw("pd", FixedGains(kp=3.0, kd=0.7))
    runner = TrialRunner(plant, law, R, RD, DT, has_velocity=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        trial = runner.run(F, 2)
        runner.run(F, 3)
    e, de, u, _ = by_hand(3.0, 0.7, True, F[:, 0], R[:, 0], RD[:, 0], -0.2, 0.3)
    np.testing.assert_array_equal(trial.u[:, 0], u)
    assert np.all((trial.u >= -0.2) & (trial.u <= 0.3))
    runner.run(F, 2)
    assert runner.saturated_samples() == int(np.sum((u <= -0.2) | (u >= 0.3))) > 0
    msgs = [str(w.message) for w in caught if issubclass(w.category, InputLimitWarning)]
    assert len(msgs) == 1  # once per law
    assert "law 'pd', trial 2" in msgs[0] and "u in [-0.2, 0.3]" in msgs[0]
    assert f"at {runner.saturated_samples()} samples" in msgs[0]
    # explicit limits override the plant's; infinite or misshapen ones mean none
    free = TrialRunner(Mass(True, limits=(lo, hi)), law, R, RD, DT, has_velocity=True,
                       input_limits=(np.array([-np.inf]), np.array([np.inf])))
    assert free.saturated_samples() == 0
    np.testing.assert_array_equal(free.run(F, 1).u[:, 0],
                                  by_hand(3.0, 0.7, True, F[:, 0], R[:, 0], RD[:, 0])[2])
    assert free.saturated_samples() == 0
    bad = TrialRunner(Mass(True), law, R, RD, DT, has_velocity=True,
                      input_limits=(np.array([-1.0, -1.0]), np.array([1.0, 1.0])))
    assert bad.run(F, 1).u.max() > 1.0  # shape (2,) for one input: ignored
    one_sided = TrialRunner(Mass(True), law, R, RD, DT, has_velocity=True,
                            input_limits=(np.array([-np.inf]), np.array([0.3])))
    with pytest.warns(InputLimitWarning, match=r"u in \[-inf, 0.3\]"):
        out = one_sided.run(F - 3.0, 1).u[:, 0]
    want = by_hand(3.0, 0.7, True, F[:, 0] - 3.0, R[:, 0], RD[:, 0], -np.inf, 0.3)[2]
    np.testing.assert_array_equal(out, want)
    assert out.max() == 0.3 and out.min() < -1.0


def test_a_failing_step_ends_the_trial_with_nan_rows() -> None:
    plant = Mass(True, fail_at=2)
    law = LearningLaw("pd", FixedGains(kp=3.0, kd=0.7))
    runner = TrialRunner(plant, law, R, RD, DT, has_velocity=True)
    trial = runner.run(F, 1)
    assert trial.failure == "doStep failed at step 2"
    assert np.all(np.isfinite(trial.y[:3])) and np.all(np.isnan(trial.y[3:]))
    assert np.all(np.isnan(trial.e[3:])) and np.all(np.isfinite(trial.u[:3]))
    np.testing.assert_array_equal(trial.u_ff, F)  # the stored input is kept whole
    diverged = TrialRunner(Mass(True, fail_at=1, exc=DivergenceError), law, R, RD, DT,
                           has_velocity=True).run(F, 1)
    assert diverged.failure is None and np.all(np.isnan(diverged.y[2:]))


def test_next_input_is_the_laws_update_or_the_learner() -> None:
    law = LearningLaw("p", FixedGains(kp=0.5, kd=0.25), mode="previous", lead=1,
                      forgetting=0.1)
    runner = TrialRunner(Mass(True), law, R, RD, DT, has_velocity=True)
    trial = runner.run(F, 1)
    np.testing.assert_array_equal(runner.next_input(trial),
                                  law.update(trial.u, trial.e, trial.de, DT))
    par = LearningLaw("par", FixedGains(kp=0.5, kd=0.0), mode="parallel", lead=0,
                      feedback=FixedGains(kp=2.0, kd=0.0))
    runner = TrialRunner(Mass(True), par, R, RD, DT, has_velocity=True)
    trial = runner.run(F, 1)
    np.testing.assert_array_equal(runner.next_input(trial), F + 0.5 * trial.e)

    class Learner:
        def next_input(self, tr):
            return np.full_like(tr.u, 7.0)

    runner.learner = Learner()
    np.testing.assert_array_equal(runner.next_input(trial), 7.0)


class TwoInputs:
    """Two decoupled integrators y_i(t_{k+1}) = y_i(t_k) + u_i(t_k)."""

    input_names = ("a", "b")
    output_names = ("ya", "yb")

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.y = np.zeros(2)

    def read(self, out: np.ndarray) -> None:
        out[:] = self.y

    def step(self, u: np.ndarray, dt: float) -> None:
        self.y = self.y + u

    def close(self) -> None:
        pass


def test_limits_per_input_on_two_inputs() -> None:
    law = LearningLaw("p", FixedGains(kp=1.0, kd=0.0))
    r = np.column_stack([np.full(4, 5.0), np.full(4, -5.0)])
    limits = ([-np.inf, -1.0], [2.0, np.inf])  # lists, one finite bound per input
    runner = TrialRunner(TwoInputs(), law, r, np.zeros_like(r), DT, has_velocity=False,
                         input_limits=limits)
    with pytest.warns(InputLimitWarning, match=r"a in \[-inf, 2\], b in \[-1, inf\]"):
        trial = runner.run(np.zeros((4, 2)), 1)
    # u = e, clipped: a at +2, b at -1; the integrators move by the clipped input
    np.testing.assert_array_equal(trial.u, [[2.0, -1.0], [2.0, -1.0], [1.0, -1.0],
                                            [0.0, -1.0]])
    np.testing.assert_array_equal(trial.y[:, 0], [0.0, 2.0, 4.0, 5.0])
    assert runner.saturated_samples() == 4
