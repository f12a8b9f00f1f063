"""The pipeline on a tiny made-up dataset: features as the Rust side
computes them, the loss falls, the export round-trips through onnxruntime,
the manifest is complete, training is reproducible."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime
import pytest
import torch

from excaval_pipeline import data, nets, scoring
from excaval_pipeline import evaluate as evaluate_module
from excaval_pipeline import select as select_module
from excaval_pipeline import train as train_module
from excaval_pipeline.calibrate import Calibration, calibrate
from excaval_pipeline.evaluate import SessionScore, bootstrap, evaluate, figures, write_report
from excaval_pipeline.export import export
from excaval_pipeline.pipeline import TRAINING_THREADS, run
from excaval_pipeline.settings import TrainSettings
from excaval_pipeline.train import train

Trained = tuple[str, str, dict[str, Any], TrainSettings]

COLUMNS = [
    data.SESSION_ID,
    data.TIME_STEP,
    data.SCORE,
    *data.DYNAMIC_FEATURES,
    *data.FEATURE_SETS["instant"],
    "Engine RPM Average",
    *data.SAFETY_FEATURES,
    "Number of times user had to restart an arc",
    "Exercise Number of goals met",
    "Exercise Time",
    data.TRAINEE_ID,
]


def write_dataset(path: str, rng: np.random.Generator) -> None:
    """Six experts (low, steady engine load, no infractions) and four
    novices (high, jumpy load, infractions), 90 s at 2 Hz each."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for k in range(10):
            expert = k < 6
            level = 15.0 if expert else 50.0
            counters = np.zeros(5)
            for i in range(180):
                t = i * 0.5
                noise = rng.normal(0, 0.5 if expert else 6.0)
                power = level + noise + 3 * np.sin(t / 7)
                if not expert and i % 40 == 39:
                    counters[rng.integers(0, 5)] += 1
                delta = 0.0 if expert or i == 0 else -float(i % 40 == 39) * 10
                # The instantaneous quantities (W, N·m, rpm) of the same load.
                instant = [power * 1.6e3, 180.0 + 8.0 * power, 1800.0]
                # The session's average engine speed, % of the rated speed:
                # the experts at the economy setting, the novices at the top.
                rpm_average = (56.6 if expert else 89.9) + rng.normal(0, 0.2)
                w.writerow(
                    [
                        f"s{k}",
                        t,
                        delta,
                        power,
                        power * 1.8 + 2,
                        power / 4,
                        *instant,
                        rpm_average,
                        *counters,
                        0,
                        i // 20,
                        t,
                        f"op{k}",
                    ]
                )


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Trained:
    d = tmp_path_factory.mktemp("tiny")
    csv_path = os.path.join(d, "tiny.csv")
    write_dataset(csv_path, np.random.default_rng(1))
    settings = TrainSettings(epochs=60, patience=60)
    out = os.path.join(d, "models")
    manifest = run(csv_path, out, settings)
    return csv_path, out, manifest, settings


def test_resampling_holds_the_latest_sample_like_the_rust_side() -> None:
    times = np.array([0.0, 0.4, 1.0, 2.5])
    values = np.array([[1.0], [2.0], [3.0], [4.0]])
    out = data.resample(times, values, 1.0)
    assert out[:, 0].tolist() == [1.0, 3.0, 3.0]
    assert data.resample(times, values, 2.0)[:, 0].tolist() == [1.0, 2.0, 3.0, 3.0, 3.0, 4.0]


def test_windows_pad_with_the_first_sample_and_infractions_count_by_session_or_window() -> None:
    pts = np.arange(10, dtype=float).reshape(5, 2)
    w = data.window_at(pts, 1, 4)
    assert w[:, 0].tolist() == [0.0, 0.0, 0.0, 2.0]
    counters = np.array([[0.0], [1.0], [1.0], [3.0], [3.0]])
    assert data.safety_at(counters, 1, 2, "window").tolist() == [1.0]
    assert data.safety_at(counters, 4, 2, "window").tolist() == [2.0]
    # Since the session began: an early infraction is never forgiven.
    assert data.safety_at(counters, 4, 2, "session").tolist() == [3.0]
    assert data.safety_at(counters, 1, 2).tolist() == [1.0]
    with pytest.raises(ValueError, match="unknown safety counts"):
        data.safety_at(counters, 1, 2, "forever")


def test_the_loss_falls(trained: Trained) -> None:
    _, _, manifest, _ = trained
    for model in ("dynamics", "safety"):
        rec = manifest["training"][model]
        assert rec["best_epoch_train_loss"] < rec["first_train_loss"], (model, rec)


def test_the_export_round_trips_through_onnxruntime(trained: Trained) -> None:
    _, out, manifest, _ = trained
    assert manifest["training"]["onnx_vs_pytorch_max_abs"] < 1e-5
    with open(os.path.join(out, "golden.json")) as f:
        golden = json.load(f)
    for model, file, name in (
        ("dynamics", "dynamics_encoder.onnx", "window"),
        ("safety", "safety_encoder.onnx", "counts"),
    ):
        sess = onnxruntime.InferenceSession(os.path.join(out, file), providers=["CPUExecutionProvider"])
        assert [i.name for i in sess.get_inputs()] == [name]
        assert [o.name for o in sess.get_outputs()] == ["mu", "logvar"]
        mu, logvar = sess.run(None, {name: np.array(golden[model][name], dtype=np.float32)})
        assert np.abs(mu - np.array(golden[model]["mu"])).max() < 1e-5
        assert np.abs(logvar - np.array(golden[model]["logvar"])).max() < 1e-5


def test_the_manifest_is_complete(trained: Trained) -> None:
    _, out, manifest, _ = trained
    with open(os.path.join(out, "manifest.json")) as f:
        on_disk = json.load(f)
    assert on_disk == json.loads(json.dumps(manifest))
    for key in ("format", "sample_rate_hz", "window", "dynamics", "safety", "training", "versions", "validation"):
        assert key in on_disk, key
    d, s = on_disk["dynamics"], on_disk["safety"]
    assert d["features"] == data.FEATURE_SETS["pace_dial"]
    assert d["kinds"] == ["level", "per_minute", "level"]
    assert "course_goals" not in d  # a running pace needs none
    assert d["score"] == "kl"
    assert s["features"] == data.SAFETY_FEATURES
    assert s["counts"] == "session"
    assert on_disk["reference"] == "expert"
    assert len(d["min"]) == len(d["max"]) == len(d["expert_range"]) == len(d["features"]) == 3
    for spec, k in ((d, d["latent"]), (s, s["latent"])):
        assert len(spec["expert"]["mean"]) == k
        cov = np.array(spec["expert"]["cov"])
        assert cov.shape == (k, k)
        assert np.all(np.linalg.eigvalsh(cov) > 0)
        assert spec["calibration"]["kl_zero"] > spec["calibration"]["kl_full"]
    assert on_disk["training"]["fingerprint"].startswith("sha256:")
    splits = on_disk["training"]["splits"]
    assert splits["seed"] == 7
    assert sorted(splits["train"] + splits["tune"] + splits["test"]) == [f"op{k}" for k in range(10)]
    for spec in (d, s):
        assert set(spec["calibration"]["meaning"]) == {"100", "80", "0"}
    for f in (d["encoder"], d["decoder"], s["encoder"]):
        assert os.path.isfile(os.path.join(out, f)), f
    v = on_disk["validation"]
    assert v["auroc"] >= 0.9, v  # the made-up novices are easy to tell apart
    assert v["test_sessions"] == len(splits["test"])
    lo, hi = v["spearman_ci"]
    assert lo <= hi


def session(trainee: str, expert: bool, k: int) -> data.Session:
    t = np.arange(3.0)
    return data.Session(
        f"{trainee}-{k}", trainee, -5.0 if expert else -60.0, t, np.zeros((3, 3)), np.zeros((3, 5)), True
    )


def test_the_splits_are_disjoint_seeded_and_spread_the_experts() -> None:
    # 12 operators with 3, 2 or 1 expert sessions of 3, 28 with none.
    sessions = [
        session(f"op{o:02}", k < (3 if o < 6 else 2 if o < 9 else 1 if o < 12 else 0), k)
        for o in range(40)
        for k in range(3)
    ]
    a = data.split_operators(sessions, 7)
    assert a == data.split_operators(sessions, 7)
    assert a != data.split_operators(sessions, 8)
    train, tune, test = set(a.train), set(a.tune), set(a.test)
    assert not train & tune
    assert not train & test
    assert not tune & test
    assert len(train | tune | test) == 40
    experts = {
        name: sum(s.expert for s in sessions if s.trainee in ops)
        for name, ops in (("train", train), ("tune", tune), ("test", test))
    }
    # 28 expert sessions dealt 0.4 / 0.2 / 0.4 by operator, most first.
    assert experts["train"] >= 10, experts
    assert experts["test"] >= 10, experts
    assert experts["tune"] >= 4, experts
    # Operators without an expert session never train.
    assert all(any(s.expert for s in sessions if s.trainee == op) for op in train)
    assert sum(1 for s in sessions if s.trainee in test and not s.expert) >= data.MIN_TEST_OTHER_SESSIONS
    assert {a.of(op) for op in train} == {"train"}
    assert a.of("nobody") is None


def test_the_calibration_is_fitted_on_the_tune_split_alone(trained: Trained) -> None:
    csv_path, _, manifest, settings = trained
    training = data.load(csv_path, settings)
    models = train(training, settings)
    base = calibrate(training, models, settings)
    # Test sessions turned into something else entirely: nothing fitted moves.
    flipped = [
        dataclasses.replace(s, dynamic=s.dynamic[::-1] * 3.0, safety=s.safety * 7.0) for s in training.test_sessions
    ]
    other = calibrate(dataclasses.replace(training, test_sessions=flipped), models, settings)
    assert other.dynamic == base.dynamic
    assert other.safety == base.safety
    assert dataclasses.asdict(base.dynamic) == {
        k: manifest["dynamics"]["calibration"][k] for k in ("kl_full", "kl_zero")
    }
    # ... and tune sessions do move it.
    tuned = [dataclasses.replace(s, dynamic=s.dynamic * 3.0) for s in training.tune_sessions]
    assert calibrate(dataclasses.replace(training, tune_sessions=tuned), models, settings).dynamic != base.dynamic


def test_the_instant_configuration_trains_on_the_instantaneous_engine_quantities(
    trained: Trained, tmp_path: Path
) -> None:
    csv_path, _, ours, settings = trained
    assert ours["dynamics"]["features"] == data.FEATURE_SETS["pace_dial"]
    assert ours["training"]["settings"]["features"] == "pace_dial"
    manifest = run(csv_path, str(tmp_path), dataclasses.replace(settings, features="instant"))
    assert manifest["dynamics"]["features"] == data.FEATURE_SETS["instant"]
    assert manifest["training"]["settings"]["features"] == "instant"
    # Normalised from the train split's points of those quantities.
    assert manifest["dynamics"]["max"][2] == 1800.0
    with pytest.raises(SystemExit, match="unknown features"):
        data.load(csv_path, dataclasses.replace(settings, features="fancy"))


def test_the_paper_configuration_has_the_papers_shapes_features_and_prior_reference(
    trained: Trained, tmp_path: Path
) -> None:
    csv_path, _, _, settings = trained
    paper = dataclasses.replace(
        settings,
        features="paper",
        reference="prior",
        dynamic_score="kl",
        teacher_forcing=1.0,
        decoder_first_point=1,
        free_bits_dynamics=0.0,
    )
    manifest = run(csv_path, str(tmp_path), paper)
    d, s = manifest["dynamics"], manifest["safety"]
    assert d["features"] == data.FEATURE_SETS["paper"]
    assert manifest["window"] == 32
    assert (d["latent"], d["hidden"], s["latent"]) == (8, 32, 2)
    assert d["kinds"] == ["level"] * 3
    assert d["score"] == "kl"
    assert s["counts"] == "session"
    assert manifest["reference"] == "prior"
    for spec, k in ((d, 8), (s, 2)):  # the KLs are to N(0, I)
        assert spec["expert"]["mean"] == [0.0] * k
        assert spec["expert"]["cov"] == np.eye(k).tolist()
    sess = onnxruntime.InferenceSession(os.path.join(str(tmp_path), d["encoder"]))
    assert [i.shape[1:] for i in sess.get_inputs()] == [[32, 3]]
    with pytest.raises(SystemExit, match="unknown reference"):
        run(csv_path, str(tmp_path), dataclasses.replace(settings, reference="median"))


def test_a_held_pace_takes_the_course_goals_from_the_most_any_session_met(trained: Trained) -> None:
    csv_path, _, _, settings = trained
    running = data.load(csv_path, settings)
    held = data.load(csv_path, dataclasses.replace(settings, pace="held"))
    assert (running.kinds, running.course_goals) == (["level", "per_minute", "level"], None)
    most = max(float(s.metrics[-1, 1]) for s in held.sessions)
    assert held.kinds == ["level", "per_minute_held", "level"]
    assert held.course_goals == most >= 1.0
    with pytest.raises(SystemExit, match="unknown pace"):
        data.load(csv_path, dataclasses.replace(settings, pace="slow"))


def test_standard_scaling_maps_the_training_points_to_mean_0_and_deviation_1() -> None:
    rng = np.random.default_rng(3)
    # A feature whose first points are a start transient (0, then 100) and
    # that runs at 26–31 after it, as the torque average does.
    pts = np.column_stack([np.r_[0.0, 100.0, rng.uniform(26, 31, 200)], rng.uniform(1, 4, 202)])
    lo, hi = data.feature_scale(pts, "standard")
    scaled = data.normalise(pts, lo, hi)
    assert np.allclose(scaled.mean(axis=0), 0.0)
    assert np.allclose(scaled.std(axis=0), 1.0)
    mlo, mhi = data.feature_scale(pts, "minmax")
    assert (mlo.tolist(), mhi[0]) == ([0.0, pts[:, 1].min()], 100.0)
    # A heavy running load (47 %) lies well outside the experts' running
    # level under the standard scale, barely under min–max.
    heavy = np.array([[47.0, 2.5]])
    assert data.normalise(heavy, lo, hi)[0, 0] > 2.0
    assert data.normalise(heavy, mlo, mhi)[0, 0] < 0.5
    with pytest.raises(ValueError, match="unknown normalisation"):
        data.feature_scale(pts, "robust")


def test_the_prediction_error_compares_each_window_with_the_prediction_made_before_it() -> None:
    windows = np.array([[[0.0], [0.0]], [[0.0], [1.0]], [[1.0], [3.0]], [[3.0], [3.0]]])
    # The prediction at p covers points p+1 … p+w; point t's window ends at t.
    predictions = np.array([[[1.0], [1.0]], [[9.0], [9.0]], [[0.0], [0.0]], [[0.0], [0.0]]])
    err = scoring.prediction_errors(windows, predictions)
    # t=0: nothing to compare; t=1: point 1 vs p=0's first row; t=2: points
    # 1, 2 vs p=0's rows; t=3: points 2, 3 vs p=1's rows.
    assert err.tolist() == [0.0, 0.0, (0.0 + 4.0) / 2, (36.0 + 36.0) / 2]


def test_bootstrap_intervals_are_reproducible_from_their_seed() -> None:
    rows = [
        SessionScore(f"s{o}-{k}", f"op{o}", o < 4, -5.0 * o - k, 90.0 - 3 * o + k, 95.0 - 4 * o, 92.0 - 3.5 * o + k)
        for o in range(10)
        for k in range(3)
    ]
    a = bootstrap(rows, 7, draws=300)
    assert a == bootstrap(rows, 7, draws=300)
    assert a != bootstrap(rows, 8, draws=300)
    point = figures(rows)
    for k, (lo, hi) in a.items():
        assert lo <= hi, k
        # A mean's percentile interval holds its estimate (a rank statistic's
        # need not: resampled operators bring ties).
        if "mean" in k:
            assert lo <= point[k] <= hi, (k, lo, point[k], hi)


def test_training_is_reproducible(trained: Trained, tmp_path: Path) -> None:
    csv_path, out, manifest, settings = trained
    again = run(csv_path, str(tmp_path), settings)
    assert json.dumps(again) == json.dumps(manifest)
    for f in ("dynamics_encoder.onnx", "safety_encoder.onnx"):
        with open(os.path.join(out, f), "rb") as a, open(os.path.join(tmp_path, f), "rb") as b:
            assert a.read() == b.read(), f


def test_training_does_not_depend_on_the_hosts_thread_count(trained: Trained, tmp_path: Path) -> None:
    csv_path, out, manifest, settings = trained
    torch.set_num_threads(1)  # a host that would train on one thread
    again = run(csv_path, str(tmp_path), settings)
    assert again["versions"]["torch_threads"] == TRAINING_THREADS
    assert json.dumps(again) == json.dumps(manifest)
    for f in ("dynamics_encoder.onnx", "safety_encoder.onnx"):
        with open(os.path.join(out, f), "rb") as a, open(os.path.join(tmp_path, f), "rb") as b:
            assert a.read() == b.read(), f


def test_the_safety_vae_does_not_move_with_the_dynamics_vaes_settings(trained: Trained) -> None:
    # A dynamics-only setting that changes how many numbers the dynamics
    # VAE draws (its latent's size: initial weights and noise) leaves the
    # safety VAE's weights bit for bit: each model draws from streams of
    # its own. (With one shared stream this failed; so did any dynamics
    # change that stopped its training at another epoch.)
    csv_path, _, _, settings = trained
    other = dataclasses.replace(settings, dyn_latent=settings.dyn_latent // 2)
    a = train(data.load(csv_path, settings), settings)
    b = train(data.load(csv_path, other), other)
    dyn_a, dyn_b = a.dynamics.state_dict(), b.dynamics.state_dict()
    assert any(not torch.equal(dyn_a[k], dyn_b[k]) for k in dyn_a), "the dynamics setting had no effect"
    safe_a, safe_b = a.safety.state_dict(), b.safety.state_dict()
    assert safe_a.keys() == safe_b.keys()
    for name, x in safe_a.items():
        assert torch.equal(x, safe_b[name]), name


def test_the_expert_rule_agrees_with_the_rusts_on_the_shared_cases() -> None:
    # The cases tests/it/rubric.rs evaluates with `Rubric::is_expert_session`.
    path = Path(__file__).resolve().parents[3] / "tests" / "data" / "expert_rule.json"
    cases = json.loads(path.read_text())["cases"]
    assert len(cases) >= 8
    for c in cases:
        assert data.is_expert(c["completed"], c["rubric"]) == c["expert"], c
        s = data.Session("s", "t", c["rubric"], np.arange(2.0), np.zeros((2, 3)), np.zeros((2, 5)), c["completed"])
        assert s.expert == c["expert"], c
    assert data.EXPERT_RULE == {"requires_completion": True, "expert_above": -25.0}


def test_free_bits_floor_each_dimensions_batch_mean_kl_and_zero_is_the_plain_kl() -> None:
    mu = torch.tensor([[0.1, 2.0], [-0.1, 1.0]])
    logvar = torch.zeros(2, 2)
    plain = nets.kl_to_standard(mu, logvar).mean()
    assert torch.equal(nets.free_bits_kl(mu, logvar, 0.0), plain)
    # Dimension 0's batch-mean KL is 0.005 nats, floored at 0.5; dimension
    # 1's is 1.25, above the floor, counted as it is.
    assert abs(float(nets.free_bits_kl(mu, logvar, 0.5)) - (0.5 + 1.25)) < 1e-6


def test_the_prediction_error_needs_a_decoder_that_starts_from_zeros(trained: Trained) -> None:
    csv_path, _, _, settings = trained
    bad = dataclasses.replace(settings, dynamic_score="prediction_error", decoder_first_point=1)
    with pytest.raises(SystemExit, match="decoder-first-point 0"):
        data.load(csv_path, bad)


@dataclasses.dataclass(frozen=True)
class Ensemble:
    """A three-member run, job by job (as ``pipeline.run`` composes them,
    but without `select`, so the members stay in seed order), with what
    each job returned."""

    csv_path: str
    out: str
    manifest: dict[str, Any]
    settings: TrainSettings
    training: data.TrainingData
    models: train_module.TrainedModels
    calibration: Calibration


@pytest.fixture(scope="module")
def ensemble(trained: Trained, tmp_path_factory: pytest.TempPathFactory) -> Ensemble:
    csv_path, _, _, settings = trained
    members = dataclasses.replace(settings, dynamics_candidates=3, dynamics_members=3)
    out = str(tmp_path_factory.mktemp("ensemble"))
    torch.set_num_threads(TRAINING_THREADS)
    training = data.load(csv_path, members)
    models = train(training, members)
    cal = calibrate(training, models, members)
    evaluation = evaluate(training, cal, members.seed)
    manifest = export(out, training, models, cal, evaluation, members)
    write_report(out, training, cal, evaluation)
    return Ensemble(csv_path, out, manifest, members, training, models, cal)


def test_an_ensembles_first_member_is_the_single_model_and_the_others_draw_from_their_own_seeds(
    trained: Trained, ensemble: Ensemble
) -> None:
    _, single_out, single, _ = trained
    out, manifest, settings = ensemble.out, ensemble.manifest, ensemble.settings
    assert (single["format"], manifest["format"]) == (1, 2)
    assert "ensemble" not in single["dynamics"]
    d = manifest["dynamics"]
    for key in ("expert", "calibration", "min", "max", "encoder", "decoder"):
        assert d[key] == single["dynamics"][key], key
    assert manifest["safety"] == single["safety"]
    for name in ("dynamics_encoder.onnx", "dynamics_decoder.onnx", "safety_encoder.onnx"):
        with open(os.path.join(single_out, name), "rb") as a, open(os.path.join(out, name), "rb") as b:
            assert a.read() == b.read(), name
    members = d["ensemble"]
    assert [m["seed"] for m in members] == [train_module.member_seed(settings.seed, k) for k in (1, 2)] == [107, 207]
    assert [m["encoder"] for m in members] == ["dynamics_encoder_1.onnx", "dynamics_encoder_2.onnx"]
    with open(os.path.join(out, "golden.json")) as f:
        golden = json.load(f)
    window = np.array(golden["dynamics"]["window"], dtype=np.float32)
    outputs = []
    for m, g in zip(members, golden["ensemble"], strict=True):
        assert m["calibration"]["kl_zero"] > m["calibration"]["kl_full"]
        assert np.all(np.linalg.eigvalsh(np.array(m["expert"]["cov"])) > 0)
        assert m["training"]["best_epoch"] >= 1
        sess = onnxruntime.InferenceSession(os.path.join(out, m["encoder"]), providers=["CPUExecutionProvider"])
        mu, logvar = sess.run(None, {"window": window})
        assert np.abs(mu - np.array(g["mu"])).max() < 1e-5
        assert np.abs(logvar - np.array(g["logvar"])).max() < 1e-5
        outputs.append(mu)
    # Three initialisations, three models.
    first = np.array(golden["dynamics"]["mu"])
    assert np.abs(outputs[0] - first).max() > 1e-3
    assert np.abs(outputs[1] - outputs[0]).max() > 1e-3


def test_adding_members_to_the_ensemble_moves_none_of_the_others(ensemble: Ensemble) -> None:
    two = dataclasses.replace(ensemble.settings, dynamics_candidates=2, dynamics_members=2)
    a, b = train(ensemble.training, two), ensemble.models
    assert len(a.ensemble) == 1
    assert len(b.ensemble) == 2
    for x, y in ((a.dynamics, b.dynamics), (a.ensemble[0].model, b.ensemble[0].model), (a.safety, b.safety)):
        sx, sy = x.state_dict(), y.state_dict()
        for name, v in sx.items():
            assert torch.equal(v, sy[name]), name


def test_the_ensembles_dynamic_score_is_its_members_mean_display(ensemble: Ensemble) -> None:
    training, cal, out = ensemble.training, ensemble.calibration, ensemble.out
    assert len(cal.ensemble) == 2
    marks = [cal.dynamic, *(m.calibration for m in cal.ensemble)]
    with open(os.path.join(out, "evaluation.json")) as f:
        rows = {r["session"]: r for r in json.load(f)["sessions"]}
    for s in training.test_sessions:
        kls = cal.step_kls[s.id]
        per_member = [scoring.display(kl, c) for kl, c in zip([kls.dynamic, *kls.dynamic_members], marks, strict=True)]
        assert np.allclose(cal.dynamic_display(kls), np.mean(per_member, axis=0))
        assert abs(rows[s.id]["dynamic"] - float(np.mean(per_member))) < 1e-9
        assert np.allclose(kls.dynamic_measure(), np.mean([kls.dynamic, *kls.dynamic_members], axis=0))
    with open(os.path.join(out, "golden.json")) as f:
        stream = json.load(f)["stream"]
    kls = cal.step_kls[stream["session"]]
    n = len(stream["time"])
    # The golden stream is the session's first points; the KL of a point
    # depends on the points before it only.
    assert np.allclose(stream["dynamic_measure"], kls.dynamic_measure()[:n])
    assert np.allclose(stream["dynamic"], cal.dynamic_display(kls)[:n])


def test_an_ensemble_scores_by_kl_and_has_at_most_max_members(ensemble: Ensemble) -> None:
    training, settings = ensemble.training, ensemble.settings
    too_many = dataclasses.replace(settings, dynamics_members=train_module.MAX_MEMBERS + 1)
    with pytest.raises(SystemExit, match="dynamics_members"):
        train(training, too_many)
    with pytest.raises(SystemExit, match="dynamics_members"):
        train(training, dataclasses.replace(settings, dynamics_members=0))
    with pytest.raises(SystemExit, match="members <= candidates"):
        train(training, dataclasses.replace(settings, dynamics_candidates=1, dynamics_members=2))
    by_error = dataclasses.replace(settings, dynamic_score="prediction_error", dynamics_members=2)
    models = train(training, dataclasses.replace(settings, dynamics_members=2, epochs=2))
    with pytest.raises(SystemExit, match="scores by KL"):
        calibrate(training, models, by_error)


def test_select_keeps_the_candidates_with_the_best_tune_dynamic_auroc_best_first(
    ensemble: Ensemble, monkeypatch: pytest.MonkeyPatch
) -> None:
    training, models, cal = ensemble.training, ensemble.models, ensemble.calibration
    # Candidate 1 best on the tune split, then 2, then 0 (the seed's own).
    by_candidate = iter([0.5, 0.9, 0.7])
    monkeypatch.setattr(select_module, "tune_auroc", lambda *_: next(by_candidate))
    two = dataclasses.replace(ensemble.settings, dynamics_members=2)
    kept, narrowed, candidates = select_module.select(training, models, cal, two)
    assert [(c.seed, c.tune_auroc_dynamic, c.kept) for c in candidates] == [
        (7, 0.5, False),
        (107, 0.9, True),
        (207, 0.7, True),
    ]
    assert kept.dynamics is models.ensemble[0].model
    assert kept.dynamics_record == models.ensemble[0].record
    assert [(m.model, m.seed) for m in kept.ensemble] == [(models.ensemble[1].model, 207)]
    assert kept.safety is models.safety
    assert narrowed.dynamic == cal.ensemble[0].calibration
    assert narrowed.reference.dynamic is cal.ensemble[0].reference
    assert narrowed.reference.safety is cal.reference.safety
    assert [m.calibration for m in narrowed.ensemble] == [cal.ensemble[1].calibration]
    for sid, k in narrowed.step_kls.items():
        full = cal.step_kls[sid]
        assert k.dynamic is full.dynamic_members[0]
        assert k.dynamic_members == (full.dynamic_members[1],)
        assert k.safety is full.safety


def test_select_ranks_by_each_candidates_own_tune_auroc_and_records_it_in_the_manifest(
    trained: Trained, tmp_path: Path
) -> None:
    csv_path, _, _, settings = trained
    chosen = dataclasses.replace(settings, dynamics_candidates=2, dynamics_members=1)
    manifest = run(csv_path, str(tmp_path), chosen)
    record = manifest["training"]["dynamics_candidates"]
    assert [c["seed"] for c in record] == [7, 107]
    assert sum(c["kept"] for c in record) == 1
    assert manifest["format"] == 1
    assert "ensemble" not in manifest["dynamics"]
    # Each candidate's tune AUROC, recomputed from its own scores.
    training = data.load(csv_path, chosen)
    cal = calibrate(training, train(training, chosen), chosen)
    marks = [cal.dynamic, cal.ensemble[0].calibration]
    for j, c in enumerate(record):
        scores = [
            float(
                scoring.display(
                    cal.step_kls[s.id].dynamic if j == 0 else cal.step_kls[s.id].dynamic_members[0], marks[j]
                ).mean()
            )
            for s in training.tune_sessions
        ]
        want = evaluate_module.auroc(scores, [s.expert for s in training.tune_sessions])
        assert c["tune_auroc_dynamic"] == want or (np.isnan(want) and np.isnan(c["tune_auroc_dynamic"]))
    best = max(range(2), key=lambda j: (record[j]["tune_auroc_dynamic"], -j))
    assert record[best]["kept"]
    assert manifest["dynamics"]["calibration"]["kl_full"] == marks[best].kl_full
    assert manifest["training"]["dynamics"]["best_epoch"] == record[best]["best_epoch"]
