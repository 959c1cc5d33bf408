"""Case hashing (canonical JSON and everything that changes the physics) and the file cache, which
reuses nothing it cannot verify."""

from __future__ import annotations

import hashlib
import json
import shutil

import pytest

import forksim
from forksim.cli.main import main as cli
from forksim.sweep import case_hash, expand, parse
from forksim.sweep import cases as C
from forksim.sweep.cache import CaseCache, checksum, result_problem

SPEC = {"sweep": {"name": "c", "evaluator": "dyno"}, "base": {"damper.spec": "linear"},
        "parameters": {"damper.damping_n_s_m": {"values": [400.0, 800.0]}}}
CFG = {"damper": {"spec": "linear", "damping_n_s_m": 400.0}}


@pytest.fixture
def fresh_environment():
    """Each test sees the environment recomputed (it is cached per process)."""
    C.environment.cache_clear()
    C.resource_digest.cache_clear()
    yield
    C.environment.cache_clear()
    C.resource_digest.cache_clear()


def test_hash_ignores_key_order_and_sees_every_value():
    a = {"damper": {"spec": "linear", "damping_n_s_m": 400.0}, "dyno": {"center_m": 0.04, "cycles": 3}}
    b = {"dyno": {"cycles": 3, "center_m": 0.04}, "damper": {"damping_n_s_m": 400.0, "spec": "linear"}}
    assert case_hash("dyno", a) == case_hash("dyno", b)
    c = json.loads(json.dumps(a))
    c["damper"]["damping_n_s_m"] = 400.0000000000001
    assert case_hash("dyno", a) != case_hash("dyno", c)
    assert case_hash("dyno", a) != case_hash("dyno", a | {"dyno": {"center_m": 0.04, "cycles": 4}})
    assert case_hash("dyno", a) != case_hash("ride", a)


@pytest.mark.parametrize("part,patch", [
    ("version", lambda mp: mp.setattr(forksim, "__version__", forksim.__version__ + ".post1")),
    ("code", lambda mp: mp.setattr(C, "code_digest", lambda: "0" * 64)),
    ("resources", lambda mp: mp.setattr(C, "resource_digest", lambda: "1" * 64)),
    ("mujoco", lambda mp: (lambda real: mp.setattr(C, "dependency_versions", lambda: {**real, "mujoco": "0.0"}))(
        C.dependency_versions())),
    ("cpu", lambda mp: mp.setattr(C, "compile_target", lambda: {"machine": "x86_64", "cpu": "other"})),
])
def test_hash_covers_everything_that_changes_the_physics(fresh_environment, part, patch, monkeypatch):
    h = case_hash("dyno", CFG)
    patch(monkeypatch)
    C.environment.cache_clear()
    assert case_hash("dyno", CFG) != h, part


def test_environment_names_the_physics_sources_dependencies_and_cpu(fresh_environment):
    env = C.environment()
    assert {"damper", "bike", "metrics", "compare"} <= set(C.CODE_PATHS)
    root = __import__("pathlib").Path(forksim.__file__).parent
    for rel in C.CODE_PATHS:
        assert (root / rel).exists(), f"CODE_PATHS names {rel}, which is not in the package"
    assert set(env["dependencies"]) == {"mujoco", "numpy", "numba", "llvmlite", "scipy"}
    assert all(v != "absent" for v in env["dependencies"].values())
    import platform

    assert env["target"]["machine"] == platform.machine() and env["target"]["cpu"]


def test_editing_a_shipped_model_changes_the_resource_digest(fresh_environment, tmp_path, monkeypatch):
    from forksim import resources

    copy = {}
    for kind in C.RESOURCE_KINDS:
        try:
            src = resources.folder(kind)
        except forksim.errors.ResourceError:
            continue
        copy[kind] = tmp_path / kind
        shutil.copytree(src, copy[kind])
    monkeypatch.setattr(resources, "folder", lambda kind: copy[kind] if kind in copy else
                        (_ for _ in ()).throw(forksim.errors.ResourceError(kind)))
    before = C.resource_digest()
    xml = copy["models"] / "bike" / "bike.xml"
    xml.write_text(xml.read_text().replace("<mujoco", "<!-- edited -->\n<mujoco", 1))
    C.resource_digest.cache_clear()
    assert C.resource_digest() != before


def test_cache_round_trip_and_tampered_config_ignored(tmp_path):
    cases = expand(parse(SPEC))
    cache = CaseCache(tmp_path, "dyno")
    res = {"metrics": {"energy_per_cycle_j": 1.25}, "error": None, "cacheable": True, "wall_s": 0.1}
    assert cache.get(cases[0]) is None and cache.rejected == []     # absent: no warning
    p = cache.put(cases[0], res)
    assert p.name == f"{cases[0].hash}.json" and cache.get(cases[0]) == res
    assert cache.get(cases[1]) is None
    doc = json.loads(p.read_text())
    assert doc["checksum"] == checksum(doc)
    doc["config"]["damper"]["damping_n_s_m"] = 999.0      # content no longer matches its hash
    p.write_text(json.dumps(doc))
    assert cache.get(cases[0]) is None
    assert not list(tmp_path.glob("**/*.tmp"))


@pytest.mark.parametrize("edited", [0.001, "fast", {}, None, [1.0], True])
def test_a_metric_edited_by_hand_is_not_reused(edited, tmp_path, caplog):
    cases = expand(parse(SPEC))
    cache = CaseCache(tmp_path, "dyno")
    p = cache.put(cases[0], {"metrics": {"energy_per_cycle_j": 1.25}, "error": None, "wall_s": 0.1})
    doc = json.loads(p.read_text())
    doc["result"]["metrics"]["energy_per_cycle_j"] = edited
    p.write_text(json.dumps(doc))
    with caplog.at_level("WARNING", logger="forksim.sweep"):
        assert cache.get(cases[0]) is None
    assert len(caplog.records) == 1 and str(p) in caplog.text and "checksum" in caplog.text
    assert cache.rejected == [(str(p), "checksum does not match its content (edited or damaged)")]


@pytest.mark.parametrize("result,needle", [
    ({"metrics": {"energy_per_cycle_j": "fast"}, "error": None}, "not a finite number"),
    ({"metrics": {"energy_per_cycle_j": {}}, "error": None}, "not a finite number"),
    ({"metrics": {"energy_per_cycle_j": float("inf")}, "error": None}, "not a finite number"),
    ({"metrics": {"colour": 1.0}, "error": None}, "not one the dyno evaluator reports"),
    ({"metrics": {}, "error": None}, "neither metrics nor an error"),
    ({"metrics": None, "error": None}, "result.metrics is NoneType"),
    ({"error": None}, "no 'metrics'"),
    ([], "not a table"),
])
def test_result_schema_refuses_what_no_evaluator_returns(result, needle):
    assert needle in result_problem("dyno", result)


def test_result_schema_accepts_what_the_evaluators_return():
    from forksim.sweep.evaluate import evaluate_case

    cfg = expand(parse(SPEC))[0].config
    out = evaluate_case("dyno", cfg)
    assert out["error"] is None and result_problem("dyno", out) is None
    assert result_problem("dyno", {"metrics": {}, "error": "ParameterError: x"}) is None


def test_a_bad_entry_is_recomputed_with_one_warning_line(tmp_path, capsys):
    spec = tmp_path / "c.toml"
    spec.write_text('[sweep]\nname = "c"\nevaluator = "dyno"\n[base]\n"damper.spec" = "linear"\n'
                    '[parameters]\n"damper.damping_n_s_m" = { values = [400.0, 800.0] }\n')
    out = tmp_path / "out"
    spec_sha = hashlib.sha256(spec.read_bytes()).hexdigest()
    assert cli(["sweep", str(spec), "--out", str(out), "--no-plots", "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    table = (out / "cases.csv").read_bytes()
    entry = sorted((out / "cache").glob("??/*.json"))[0]
    doc = json.loads(entry.read_text())
    doc["result"]["metrics"]["peak_force_n"] = 0.0        # a design made to look better
    entry.write_text(json.dumps(doc))
    assert cli(["sweep", str(spec), "--out", str(out), "--no-plots", "--json"]) == 0
    cap = capsys.readouterr()
    second = json.loads(cap.out)
    warnings = [line for line in cap.err.splitlines() if line.startswith("forksim")]
    assert len(warnings) == 1 and warnings[0].startswith("forksim sweep: warning: ") and str(entry) in warnings[0]
    assert second["computed"] == 1 and second["cached"] == first["cases"] - 1
    assert (out / "cases.csv").read_bytes() == table           # the recomputed value, not the edited one
    assert json.loads(entry.read_text())["checksum"] == checksum(json.loads(entry.read_text()))
    assert hashlib.sha256(spec.read_bytes()).hexdigest() == spec_sha
