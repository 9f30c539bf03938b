"""Current-trial PD sensitivity over frequency (python-control)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from ilc_cosim.analysis import double_integrator_bound, sensitivity_response, sensitivity_system


def _double_integrator(m: float):
    return control.ss([[0, 1], [0, 0]], [[0], [1 / m]], np.eye(2), np.zeros((2, 1)))


@pytest.mark.parametrize(("m", "kp"), [(2.0, 50.0), (25.5, 500.0), (0.68, 50.0)])
def test_double_integrator_sensitivity_below_one_iff_kd_squared_ge_2kpm(m, kp) -> None:
    kd_star = double_integrator_bound(kp, m)
    assert kd_star**2 == pytest.approx(2 * kp * m)
    omega = np.logspace(-2, 5, 3000)
    above = sensitivity_response(sensitivity_system(_double_integrator(m), [kp],
                                                    [1.001 * kd_star]), omega)
    assert above.peak <= 1.0 and not above.amplifying_bands
    below = sensitivity_response(sensitivity_system(_double_integrator(m), [kp],
                                                    [0.95 * kd_star]), omega)
    assert below.peak > 1.0
    # |S|^2 - 1 has the sign of kp^2 + (kd^2 - 2 kp m) w^2: > 1 above w* = kp/sqrt(2kpm - kd^2)
    w_star = kp / np.sqrt(2 * kp * m - (0.95 * kd_star) ** 2)
    lo, hi = below.amplifying_bands[0]
    assert lo == pytest.approx(w_star, rel=0.01) and hi == omega[-1]
    assert above.high_frequency_limit == below.high_frequency_limit == 1.0


def test_sampled_plant_always_has_a_band_above_one() -> None:
    """Discrete Bode integral: even with kd^2 > 2 kp m the sampled loop amplifies somewhere."""
    m, kp, dt = 2.0, 50.0, 1e-3
    plant = control.sample_system(_double_integrator(m), dt, "zoh")
    kd = 1.5 * double_integrator_bound(kp, m)
    resp = sensitivity_response(sensitivity_system(plant, [kp], [kd]))
    assert resp.amplifying_bands and resp.amplifying_bands[-1][1] == pytest.approx(np.pi / dt)
    assert 1.0 < resp.high_frequency_limit < 1.1
