"""The streamed run store: what ``[output] store`` keeps, readers of one trial or one
signal, resume giving bit-identical results, runs read while written or after a kill."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from linear_plants import ScalarDelayPlant
from results_helpers import tiny_config

from ilc_cosim.config import OutputConfig, builtin_toml_text, load_experiment
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.results import h5store
from ilc_cosim.results.run_store import RunStore, load_run, record_run, resume_run

FIELDS = ("y", "u", "u_ff", "e", "de", "kp", "kd")


def _tiny(iterations: int, store: str = "all"):
    return dataclasses.replace(tiny_config(), iterations=iterations,
                               output=OutputConfig(store=store))


@pytest.mark.parametrize(("store", "kept"), [
    ("all", list(range(1, 13))),
    ("every:4", [1, 4, 8, 12]),
    ("every:5", [1, 5, 10, 12]),
    ("milestones", [1, 5, 10, 12]),
])
def test_store_setting_keeps_exactly_the_trials_it_says(tmp_path, store, kept) -> None:
    result = record_run(_tiny(12, store), tmp_path / "run", plant=ScalarDelayPlant(1.0), quiet=True)
    run = load_run(tmp_path / "run")
    for lr in result.laws:
        assert run.kept_iterations(lr.law.name) == kept
        assert run.complete_trials(lr.law.name) == 12
        assert len(run.curve(lr.law.name, "y")) == 12  # metrics of every trial
        with pytest.raises(KeyError, match="not stored") if len(kept) < 12 else _nothing():
            run.trial(lr.law.name, 2)


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_milestones_keep_30_and_the_last_trial_of_a_stopped_law(tmp_path) -> None:
    cfg = dataclasses.replace(_tiny(40, "milestones"),
                              stop=dataclasses.replace(tiny_config().stop, tolerance=1e-3))
    result = record_run(cfg, tmp_path / "run", plant=ScalarDelayPlant(1.0), quiet=True)
    run = load_run(tmp_path / "run")
    for lr in result.laws:
        n = lr.verdict.iterations
        assert run.kept_iterations(lr.law.name) == sorted(
            {k for k in (1, 5, 10, 30) if k <= n} | {n})


def test_readers_return_the_trials_bit_for_bit(tmp_path) -> None:
    cfg = _tiny(5)
    kept = run_experiment(cfg, quiet=True, keep_trials=True, plant=ScalarDelayPlant(1.0))
    record_run(cfg, tmp_path / "run", plant=ScalarDelayPlant(1.0), quiet=True)
    run = load_run(tmp_path / "run")
    for lr in kept.laws:
        for tr in lr.trials:
            back = run.trial(lr.law.name, tr.iteration)
            for f in FIELDS:
                np.testing.assert_array_equal(getattr(back, f), getattr(tr, f))
        its, y = run.signal(lr.law.name, "y")
        np.testing.assert_array_equal(its, [1, 2, 3, 4, 5])
        np.testing.assert_array_equal(y, np.stack([tr.y[:, 0] for tr in lr.trials]))
        its, e = run.signal(lr.law.name, "y", field="e")
        np.testing.assert_array_equal(e, np.stack([tr.e[:, 0] for tr in lr.trials]))
    np.testing.assert_array_equal(run.t, kept.t)
    with pytest.raises(KeyError, match="no signal 'q9'"):
        run.signal("p", "q9")
    with pytest.raises(KeyError, match="no law named"):
        run.trial("nope", 1)


def test_run_experiment_without_a_sink_keeps_only_the_last_trial() -> None:
    result = run_experiment(_tiny(4), quiet=True, plant=ScalarDelayPlant(1.0))
    for lr in result.laws:
        assert lr.kept_trials is None
        assert lr.last_trial.iteration == 4
        assert len(lr.metrics) == 4
        with pytest.raises(AttributeError, match="keep_trials=True"):
            _ = lr.trials


@pytest.mark.parametrize("store", ["all", "every:2"])
def test_resume_gives_the_uninterrupted_run_bit_for_bit(tmp_path, store) -> None:
    record_run(_tiny(9, store), tmp_path / "whole", plant=ScalarDelayPlant(1.0), quiet=True)
    record_run(_tiny(3, store), tmp_path / "parts", plant=ScalarDelayPlant(1.0), quiet=True)
    resume_run(tmp_path / "parts", iterations=6, plant=ScalarDelayPlant(1.0), quiet=True)
    resumed = resume_run(tmp_path / "parts", iterations=9, plant=ScalarDelayPlant(1.0), quiet=True)
    a, b = load_run(tmp_path / "whole"), load_run(tmp_path / "parts")
    for name in ("metrics.csv", "inputs.csv"):
        assert (tmp_path / "whole" / name).read_bytes() == (tmp_path / "parts" / name).read_bytes()
    for law in a.law_names:
        assert a.kept_iterations(law) == b.kept_iterations(law)
        for k in a.kept_iterations(law):
            ta, tb = a.trial(law, k), b.trial(law, k)
            for f in FIELDS:
                np.testing.assert_array_equal(getattr(ta, f), getattr(tb, f))
    assert [lr["verdict"] for lr in a.info["laws"]] == [lr["verdict"] for lr in b.info["laws"]]
    assert len(b.info["resumed"]) == 2 and b.status == "complete"
    assert [lr.verdict.iterations for lr in resumed.laws] == [9, 9]


def test_resume_refuses_fewer_iterations_than_done(tmp_path) -> None:
    record_run(_tiny(4), tmp_path / "run", plant=ScalarDelayPlant(1.0), quiet=True)
    with pytest.raises(ConfigError, match="already has 4 trials"):
        resume_run(tmp_path / "run", iterations=3, plant=ScalarDelayPlant(1.0), quiet=True)


def test_incomplete_trials_are_ignored_on_read_and_trimmed_on_resume(tmp_path) -> None:
    """A writer killed between writing a trial and committing it: the trial is not read,
    and resuming rewrites it."""
    record_run(_tiny(3), tmp_path / "whole", plant=ScalarDelayPlant(1.0), quiet=True)
    out = tmp_path / "run"
    record_run(_tiny(3), out, plant=ScalarDelayPlant(1.0), quiet=True)
    h5py = pytest.importorskip("h5py")
    with h5py.File(out / "run.h5", "a") as f:  # un-commit trial 3 of both laws
        for law in ("p", "fast"):
            f[f"laws/{law}/committed"][:] = [2, 2]  # trials, signal rows
            f[f"laws/{law}/verdict"][0] = b""
            f[f"laws/{law}/y"][2] = -1.0  # what a torn write could leave
    info = json.loads((out / "run.json").read_text())
    (out / "run.json").write_text(json.dumps({**info, "status": "running"}))
    run = load_run(out)
    assert run.kept_iterations("p") == [1, 2] and len(run.curve("p", "y")) == 2
    resume_run(out, plant=ScalarDelayPlant(1.0), quiet=True)
    a, b = load_run(tmp_path / "whole"), load_run(out)
    np.testing.assert_array_equal(a.trial("p", 3).y, b.trial("p", 3).y)
    assert (tmp_path / "whole" / "metrics.csv").read_bytes() == (out / "metrics.csv").read_bytes()


def test_output_store_setting_is_validated_naming_file_and_key(tmp_path) -> None:
    path = tmp_path / "x.toml"
    for bad, match in (('store = "every:0"', "output.store"), ('store = "some"', "output.store"),
                       ("store = 3", "output.store"), ('keep = "all"', "unknown key 'keep'")):
        path.write_text(builtin_toml_text("paper-literal").replace('store = "all"', bad))
        with pytest.raises(ConfigError, match=match) as info:
            load_experiment(path)
        assert str(path) in str(info.value)
    literal = builtin_toml_text("paper-literal")
    path.write_text(literal.replace('store = "all"', 'store = "every:7"'))
    assert load_experiment(path).output == OutputConfig(store="every:7")


def test_a_second_writer_is_refused(tmp_path) -> None:
    record_run(_tiny(2), tmp_path / "run", plant=ScalarDelayPlant(1.0), quiet=True)
    with RunStore(tmp_path / "run", resume=True):
        with pytest.raises(ConfigError, match="another process is writing"):
            RunStore(tmp_path / "run", resume=True)


def test_store_file_is_plain_hdf5_with_named_signals(tmp_path) -> None:
    record_run(_tiny(2), tmp_path / "run", plant=ScalarDelayPlant(1.0), quiet=True)
    h5py = pytest.importorskip("h5py")
    with h5py.File(tmp_path / "run" / h5store.STORE_FILE, "r") as f:  # a clean close
        assert list(f.attrs["output_names"]) == ["y"]
        assert f["laws/p/y"].shape == (2, 101, 1)
        assert f["laws/p/y"].chunks == (1, 101, 1)  # one chunk per trial
        assert list(f["laws/p/metrics"].attrs["columns"]) == [
            "max_abs_error:y", "rms_error:y", "peak_abs:u", "start_abs:u", "rms_input:u",
            "input_change:all", "saturated:all"]
        assert f["laws/p/metrics"].shape == (2, 7)
        assert f["laws/p/metrics"][1, 0] == load_run(tmp_path / "run").curve("p", "y")[1]
        assert list(f["laws/p/committed"]) == [2, 2]


def test_run_json_holds_the_experiment_exactly() -> None:
    """What --resume rebuilds from run.json equals the configuration that ran."""
    import tomllib

    from ilc_cosim.config import parse_experiment
    from ilc_cosim.results.run_files import experiment_to_dict

    text = (builtin_toml_text("paper-literal").replace("divergence_factor = 100.0",
                                      "divergence_factor = 100.0\ntolerance = 1e-3")
            .replace('kd = [250.0, 80.0, 15.0]\n', 'kd = [250.0, 80.0, 15.0]\nforgetting = 0.1\n'
                     'input_limit = [900.0, 400.0, 0.1]\nq_filter = { cutoff = 4.5, order = 3 }\n')
            .replace('store = "all"', 'store = "every:3"'))
    cfg = parse_experiment(tomllib.loads(text), "x.toml")
    back = parse_experiment(json.loads(json.dumps(experiment_to_dict(cfg))), "x.toml")
    assert back == cfg
    assert back.laws[0].q_filter.order == 3 and back.output.store == "every:3"


def test_a_run_that_died_before_its_run_json_is_replaced(tmp_path) -> None:
    """Killed between creating the directory and writing run.json: no trial was run, so
    the next run may use the directory (unless a live process still holds its lock)."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "run.lock").touch()
    (out / ".run.h5.tmp").write_bytes(b"torn")
    with RunStore(out, resume=False):  # holds the lock, as a live writer would
        with pytest.raises(ConfigError, match="another process is writing"):
            RunStore(out)
    (out / ".run.h5.tmp").write_bytes(b"torn")
    record_run(_tiny(2), out, plant=ScalarDelayPlant(1.0), quiet=True)
    assert load_run(out).status == "complete"
    assert not (out / ".run.h5.tmp").exists()
