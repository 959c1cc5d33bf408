"""forksim.errors: each exception carries its data as fields and its exit status."""

from __future__ import annotations

import signal

from forksim.errors import (CalibrationError, ForksimError, Interrupted, OutputError, ParameterError,
                            SimulationDiverged, TerrainError, UsageError)


def test_input_errors_keep_their_parts_and_relocate():
    e = ParameterError(source="valve 'cn'", key="mass_kg", problem="must be > 0, got -1")
    assert str(e) == "valve 'cn': mass_kg: must be > 0, got -1" and e.exit_code == 1
    moved = e.at("p.toml", "cn")
    assert type(moved) is ParameterError and str(moved) == "p.toml: cn.mass_kg: must be > 0, got -1"
    assert (moved.source, moved.key, moved.problem) == ("p.toml", "cn.mass_kg", "must be > 0, got -1")
    plain = TerrainError("a whole message")          # the one-message form keeps working
    assert str(plain.at("t.toml")) == "t.toml: a whole message" and plain.key is None


def test_exit_status_by_kind():
    assert UsageError("must be >= 1, got 0", "--seeds").exit_code == 2
    assert str(UsageError("must be >= 1, got 0", "--seeds")) == "--seeds: must be >= 1, got 0"
    for e in (OutputError("x", "is the input x"), CalibrationError("no", evaluations=3, worst_residual=0.5),
              SimulationDiverged(1.0, "nan"), ParameterError("x")):
        assert isinstance(e, ForksimError) and e.exit_code == 1


def test_simulation_diverged_carries_time_cause_component_and_telemetry():
    e = SimulationDiverged(1.5, "force is not finite", "damper")
    assert (e.time_s, e.cause, e.component, e.telemetry) == (1.5, "force is not finite", "damper", None)
    assert str(e) == "simulation diverged at t = 1.5000 s: damper: force is not finite"
    assert str(SimulationDiverged(0.25, "x")) == "simulation diverged at t = 0.2500 s: x"   # old form
    assert SimulationDiverged(0.0, "x", telemetry={"/fork": {}}).telemetry == {"/fork": {}}


def test_interrupted_is_a_keyboard_interrupt_with_its_signal():
    e = Interrupted(signal.SIGTERM)
    assert isinstance(e, KeyboardInterrupt) and e.signum == signal.SIGTERM


def test_every_forksim_error_is_importable_from_forksim_and_listed():
    import inspect

    import forksim
    import forksim.errors as errors

    children = {name for name, cls in vars(errors).items()
                if inspect.isclass(cls) and issubclass(cls, ForksimError) and cls.__module__ == errors.__name__}
    assert {"DamperError", "RiderCrashed", "OutputError", "UsageError", "InputError", "CalibrationError",
            "ResourceError"} <= children
    for name in children:
        assert name in forksim.__all__ and getattr(forksim, name) is getattr(errors, name), name


def test_a_log_error_carries_the_path_it_is_about(tmp_path):
    import forksim
    from forksim.errors import LogError

    missing = tmp_path / "nope.mcap"
    try:
        forksim.log.read(missing)
    except LogError as e:
        assert (e.path, e.problem) == (str(missing), "no such file") and str(e) == f"{missing}: no such file"
    else:
        raise AssertionError("reading a missing log raised nothing")
    text = tmp_path / "notes.mcap"
    text.write_text("not a log, some text\n" * 10)
    try:
        forksim.log.read(text)
    except LogError as e:
        assert e.path == str(text) and "MCAP" in e.problem
    no_file = LogError("begin: called twice")          # a writer used out of order: about no file
    assert (no_file.path, no_file.problem, str(no_file)) == (None, "begin: called twice", "begin: called twice")


def test_a_damper_error_names_the_partial_log_it_kept():
    from forksim.errors import DamperError

    e = DamperError("mypkg.dampers:Raises", 1.0, "advance() raised RuntimeError: stuck", log_path="logs/x.partial.mcap")
    assert e.log_path == "logs/x.partial.mcap"
    assert str(e) == ("damper mypkg.dampers:Raises failed at t = 1.0000 s: advance() raised RuntimeError: stuck; "
                      "the log so far: logs/x.partial.mcap")
    assert DamperError("d", 1.0, "x").log_path is None and "log so far" not in str(DamperError("d", 1.0, "x"))


def test_a_runaway_divergence_names_the_damper_and_its_last_force():
    e = SimulationDiverged(1.001, "fork travel more than 1 cm outside its range", "fork",
                           damper="mypkg.dampers:SignFlip", damper_force_n=-31234.5)
    assert (e.damper, e.damper_force_n) == ("mypkg.dampers:SignFlip", -31234.5)
    assert str(e) == ("simulation diverged at t = 1.0010 s: fork: fork travel more than 1 cm outside its range "
                      "(damper mypkg.dampers:SignFlip, whose last force was -3.123e+04 N)")
