"""The analysis figures the README quotes for the literal paper laws (||T||_2 = 1.532,
rate 1.29 per trial, rho = 1), checked against an independent computation: the learning
map ``T`` as a dense matrix built by central finite differences of the master itself
(``TrialRunner.run`` + ``next_input`` on the CasADi arm, started on the reference and fed
the reference's inputs), its SVD, its eigenvalues and its powers, compared with
:mod:`ilc_cosim.analysis` (``learning_map_for`` / ``map_figures``) on the same short
trial. Then the README's own numbers, from the analysis on a 1 s trial (``T`` is causal,
so a longer trial only adds rows and columns; 1 s gives the 10 s figures to 7 digits)."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from ilc_cosim.analysis.conditions import (
    analyze_law,
    learning_map_for,
    linearise_experiment,
    map_figures,
)
from ilc_cosim.config import paper_literal_experiment
from ilc_cosim.master.plant_setup import open_plant
from ilc_cosim.master.trial import TrialRunner
from ilc_cosim.model import load_builtin_model
from ilc_cosim.model.linearise import reference_states
from ilc_cosim.reference import time_grid

DURATION = 0.05  # s: 51 samples, 153 x 153 map
EPS = 1e-4  # N m: central differences, truncation O(EPS^2), rounding ~1e-16 |u| / EPS


def short_paper(duration: float):
    cfg = paper_literal_experiment()
    return dataclasses.replace(
        cfg, trial=dataclasses.replace(cfg.trial, duration=duration),
        plant=dataclasses.replace(cfg.plant, backend="casadi", align_start=True))


@pytest.fixture(scope="module")
def master_map() -> dict:
    """``T`` of both paper laws by finite differences of the master, around the trial
    that starts on the reference with the stored input = the reference's inputs."""
    cfg = short_paper(DURATION)
    pc, dt = cfg.plant, cfg.trial.step
    t = time_grid(DURATION, dt)
    values, rates = cfg.reference.evaluate(t)
    cols = [cfg.reference.signal_names.index(nm) for nm in pc.outputs]
    r, rd = values[:, cols], rates[:, cols]
    model = load_builtin_model(pc.model)
    _, u_ref = reference_states(model, pc.outputs, pc.velocities, r, rd,
                                model.parameter_vector(pc.parameters), dt)
    f0 = np.vstack([u_ref, u_ref[-1:]])  # u(t_N) is never applied
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for law in cfg.laws:
            with open_plant(pc, r0=r[0], rd0=rd[0]) as handle:
                plant = handle.plant
                runner = TrialRunner(plant, law, r, rd, dt, has_velocity=True)
                trial = runner.run(f0, 1)
                size = f0.size
                dense = np.empty((size, size))
                for i in range(size):
                    d = np.zeros(size)
                    d[i] = EPS
                    d = d.reshape(f0.shape)
                    up = runner.next_input(runner.run(f0 + d, 1))
                    down = runner.next_input(runner.run(f0 - d, 1))
                    dense[:, i] = ((up - down) / (2 * EPS)).ravel()
            out[law.name] = {"dense": dense, "e": trial.e}
    out["cfg"] = cfg
    return out


@pytest.mark.parametrize("name", ["pd", "self_learning"])
def test_finite_difference_map_of_the_master_equals_the_analysis(master_map, name) -> None:
    cfg = master_map["cfg"]
    law = next(law for law in cfg.laws if law.name == name)
    fd = master_map[name]["dense"]
    # the master's trial tracks the reference to 5e-8 rad (the inverse-dynamics inputs
    # are second-order accurate), so it is linearised where the analysis linearises
    assert np.abs(master_map[name]["e"]).max() < 1e-7
    tmap = learning_map_for(linearise_experiment(cfg, duration=DURATION), law)
    analysis = tmap.dense()
    # FD around the master's trajectory vs exact Jacobians along the reference: measured
    # 4.7e-9 (max |T| = 1); 5e-8 is ~10x
    np.testing.assert_allclose(fd, analysis, rtol=0, atol=5e-8)
    nu, n = 3, len(fd) // 3 - 1  # N steps, N + 1 samples
    # causality, exactly: no stored input changes anything at an earlier sample
    for k in range(n + 1):
        assert np.all(fd[nu * k:nu * (k + 1), nu * (k + 1):] == 0.0), k
    # eigenvalues: T is block lower triangular, so they are those of its diagonal blocks,
    # which are the identity in current mode (no input acts within its own sample):
    # rho(T) = 1; measured deviation 3.3e-11 (FD rounding)
    blocks = np.array([fd[nu * k:nu * (k + 1), nu * k:nu * (k + 1)] for k in range(n + 1)])
    np.testing.assert_allclose(blocks, np.broadcast_to(np.eye(nu), blocks.shape), rtol=0,
                               atol=3e-10)
    figs = map_figures(tmap, horizon=100, norm_tol=1e-10)
    rho_fd = np.max(np.abs(np.linalg.eigvals(blocks[:n])))
    assert figs["rho"] == 1.0 and abs(rho_fd - 1.0) < 3e-10
    # the figures use the N active samples (u(t_N) is a decoupled neutral mode)
    active = fd[:nu * n, :nu * n]
    np.testing.assert_array_equal(fd[:nu * n, nu * n:], 0.0)
    sigma = np.linalg.svd(active, compute_uv=False)[0]
    # ||T||_2, SVD of the FD map vs ARPACK on the analysis' map: measured 9.4e-11 relative
    # (pd) and 5.5e-9 (self_learning, whose gains see the master's 5e-8 error, not 0);
    # 5e-8 is ~10x
    assert figs["norm"] == pytest.approx(sigma, rel=5e-8)
    assert sigma == pytest.approx(1.4339, abs=1e-4)  # 0.05 s: below the 1 s / 10 s 1.532
    # the growth rate per trial over 100 trials, by exact powers of the dense FD map:
    # (||T^100|| / ||T^75||)^(1/25); the analysis' block power iteration is a lower-bound
    # estimate of the same: measured 1.28909 (exact) vs 1.28593 (estimate), 0.25 %
    checked = (1, 10, 50, 75, 100)
    power, amp = np.eye(len(active)), {}
    for k in range(1, 101):
        power = active @ power
        if k in checked:
            amp[k] = np.linalg.svd(power, compute_uv=False)[0]
    exact_rate = (amp[100] / amp[75]) ** (1 / 25)
    assert exact_rate == pytest.approx(1.2891, abs=1e-4)
    # measured 0.25 % apart; 1 % is 4x (the estimate's error depends on its start block)
    assert figs["growth"].rate == pytest.approx(exact_rate, rel=0.01)
    # and the transient: the estimate never exceeds the exact ||T^k|| of the map it
    # iterates (a lower bound, as documented): exact powers of the analysis' dense map
    exact = analysis[:nu * n, :nu * n]
    power = np.eye(len(exact))
    for k in range(1, 101):
        power = exact @ power
        if k in checked:
            bound = np.linalg.svd(power, compute_uv=False)[0]
            assert figs["growth"].amplification[k - 1] <= bound * (1 + 1e-12), k
            # and the FD map's powers agree with it: 5.5e-9 per factor, ~k times that
            assert amp[k] == pytest.approx(bound, rel=1e-6), k


def test_the_readme_figures_of_the_paper_literal_laws() -> None:
    """README: ||T||_2 = 1.532, asymptotic (symbol) rate 1.29, rho = 1, no convergence,
    for both literal paper laws (equal gains at zero error, hence the same map)."""
    cfg = short_paper(1.0)
    le = linearise_experiment(cfg, duration=1.0)
    pd, sl = cfg.laws
    rep = analyze_law(cfg, pd, linearised=le, norm_tol=1e-6)
    assert f"{rep.norm_bound:.4g}" == "1.532"  # measured 1.5321084 (10 s: 1.5321086)
    assert f"{rep.asymptotic_rate:.3g}" == "1.29"  # measured 1.2897
    assert rep.spectral_radius == 1.0
    assert rep.converges is False and rep.verdict == "diverges"
    # the block power estimate over the default 60-trial horizon: measured 1.2800717 (the
    # 10 s paper-literal run: 1.279, the README's table); deterministic, so 1e-4 only
    # leaves room for BLAS rounding across machines
    assert rep.growth_rate == pytest.approx(1.28007, abs=1e-4)
    # the self-learning law's map at zero error is the same map, exactly: kp(0) = a_p,
    # kd(0) = a_d + b_d / (1 + c_d) = Kd, and d(kp(e) e)/de = kp(0) at e = 0
    maps = [learning_map_for(le, law) for law in (pd, sl)]
    np.testing.assert_array_equal(maps[0].kc, maps[1].kc)
    np.testing.assert_array_equal(maps[0].kl, maps[1].kl)
    assert sl.mode == pd.mode and sl.lead == pd.lead and sl.forgetting == pd.forgetting
    assert sl.q_filter is None and pd.q_filter is None
