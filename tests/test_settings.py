"""Each experiment setting is declared once (bench.settings): the experiment-file reader, the
checks, `bench run`'s options, `with_overrides` and the resume check all come from the
declarations, so a setting added by one declaration appears in all of them."""

from __future__ import annotations

import contextlib
import io
import json
import math
import sys
from dataclasses import dataclass, fields, replace
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import bench.cli as cli
import bench.experiment as experiment
from bench.errors import ConfigError
from bench.experiment import Entry, Experiment, experiment_from_dict, with_overrides
from bench.harness import EXECUTION_KEYS, run_campaign
from bench.identity import canonical_json
from bench.plugins import load_registry
from bench.problem import Budget
from bench.settings import EXECUTION, declared, option, run_options, setting

FAULTY = Path(__file__).parent / "plugins" / "faulty.py"


def bench(*args: str) -> tuple[int, str, str]:
    """`bench ARGS` in this process (so a patched declaration table is the one it reads)."""
    out, err = io.StringIO(), io.StringIO()
    old_argv, sys.argv = sys.argv, ["bench", "--plugin", str(FAULTY), *args]
    code = 0
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            cli.main()
    except SystemExit as exc:
        code = int(exc.code or 0)
    finally:
        sys.argv = old_argv
    return code, out.getvalue(), err.getvalue()


def one_error_line(result: tuple[int, str, str]) -> str:
    code, _, err = result
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: "), (code, err)
    return lines[0]


# -- the declarations of Experiment -----------------------------------------------------------------
def test_every_field_is_a_setting_and_the_file_keys_are_the_fields():
    names = [s.name for s in declared(Experiment)]
    assert names == [f.name for f in fields(Experiment)]
    with pytest.raises(ConfigError) as info:
        experiment_from_dict({"trails": 3})
    known = str(info.value).partition("known: ")[2].split(", ")
    assert known == sorted(names)


def test_execution_settings_and_the_budget_are_read_from_the_declarations():
    assert EXECUTION_KEYS == ("jobs", "executor", "scheduler", "memory_limit_mb")
    assert {f.name for f in fields(Budget)} <= {s.name for s in declared(Experiment)}


def test_help_lists_every_declared_option(monkeypatch):
    monkeypatch.setenv("COLUMNS", "250")
    code, out, _ = bench("run", "--help")
    assert code == 0
    for s, o in run_options(Experiment):
        for name in o.names:
            assert f" {name} " in out, (s.name, name)
        assert o.help.split(" (")[0][:40] in out, o.help


def test_an_undeclared_field_is_refused():
    @dataclass(frozen=True)
    class Sloppy(Experiment):
        colour: str = "blue"

    with pytest.raises(TypeError, match=r"Sloppy\.colour is not declared with setting"):
        declared(Sloppy)


@settings(max_examples=60, deadline=None)
@given(
    trials=st.integers(1, 100_000), seed=st.integers(0, 2**63), jobs=st.integers(1, 1024),
    time_limit=st.none() | st.floats(1e-3, 7 * 86400.0), max_iterations=st.none() | st.integers(1, 10**12),
    max_checks=st.integers(1, 10**15),
    clock=st.sampled_from(["wall", "cpu"]), limits=st.sampled_from(["report", "enforce"]),
    start_time_s=st.floats(-1e12, 1e12), memory=st.none() | st.floats(1.0, 1e9),
    name=st.text(st.characters(min_codepoint=33, max_codepoint=0x2FF), min_size=1, max_size=20).filter(str.strip),
    metrics=st.none() | st.lists(st.sampled_from(["clearance", "heading"]), max_size=2).map(tuple),
    smoothers=st.lists(st.sampled_from(["none", "turns", "shortcut"]), min_size=1, max_size=3, unique=True),
    currents=st.none() | st.builds(Entry, st.sampled_from(["uniform", "eddy"]), st.fixed_dictionaries({"u": st.floats(-2, 2)})),
)
def test_a_config_json_reads_back_as_the_experiment_it_was_written_from(
        trials, seed, jobs, time_limit, max_iterations, max_checks, clock, limits, start_time_s, memory, name, metrics,
        smoothers, currents):
    exp = Experiment(
        planners=(Entry("aco", {"n_ants": 4}, "a4", smoothers=(Entry("turns"),)), Entry("rrtstar")),
        trials=trials, seed=seed, jobs=jobs, time_limit=time_limit, max_iterations=max_iterations,
        max_checks=max_checks, clock=clock, limits=limits, start_time_s=start_time_s, memory_limit_mb=memory, name=name,
        metrics=metrics, smoothers=tuple(Entry(s) for s in smoothers), currents=currents,
        score_currents=currents, cost=Entry("energy", {"speed": "optimal"}),
    )
    exp.validate()
    assert experiment_from_dict(json.loads(canonical_json(exp.to_dict()))) == exp


# -- a setting added by one declaration ---------------------------------------------------------------
@pytest.fixture
def wobbly(monkeypatch):
    """The experiment with two more settings, one declaration each: `wobble` changes results,
    `helpers` is an execution setting."""

    @dataclass(frozen=True)
    class Wobbly(Experiment):
        wobble: float = setting(option("--wobble", help="How far trials wobble."),
                                default=1.0, bounds=(0, 2), must="0 to 2")
        helpers: int = setting(option("--helpers", help="Helper threads per worker."),
                               default=0, role=EXECUTION, bounds=(0, 8), must="0 to 8 threads")

    monkeypatch.setattr(experiment, "Experiment", Wobbly)
    monkeypatch.setattr(cli, "Experiment", Wobbly)
    monkeypatch.setattr(cli.run, "__signature__", cli.run_signature())
    return Wobbly


def test_a_new_setting_is_read_from_files_and_checked(wobbly, tmp_path):
    exp = experiment_from_dict({"planners": ["t_over"], "wobble": 1.5, "helpers": 3})
    assert isinstance(exp, wobbly) and (exp.wobble, exp.helpers) == (1.5, 3)
    assert experiment_from_dict({}).wobble == 1.0  # its default
    with pytest.raises(ConfigError, match=r"^wobble must be a number, got 'far'$"):
        experiment_from_dict({"wobble": "far"})
    with pytest.raises(ConfigError, match=r"^helpers must be an integer, got 1\.5$"):
        experiment_from_dict({"helpers": 1.5})
    with pytest.raises(ConfigError, match=r"known: .*helpers.*wobble"):
        experiment_from_dict({"wobbel": 1.0})
    with pytest.raises(ConfigError, match=r"^wobble must be 0 to 2, got 2\.5; helpers must be 0 to 8 threads, got 9$"):
        replace(exp, wobble=2.5, helpers=9).validate()
    assert with_overrides(exp, wobble=0.25).wobble == 0.25
    (tmp_path / "good.toml").write_text('planners = ["t_over"]\nwobble = 0.5\nhelpers = 2\n')
    read = experiment.load_experiment(tmp_path / "good.toml")
    assert isinstance(read, wobbly) and (read.wobble, read.helpers, read.name) == (0.5, 2, "good")
    (tmp_path / "exp.toml").write_text('planners = ["t_over"]\nwobble = 7.0\n')
    line = one_error_line(bench("run", str(tmp_path / "exp.toml"), "--results-dir", str(tmp_path), "--quiet"))
    assert line == "error: wobble must be 0 to 2, got 7.0"


def test_a_new_setting_is_an_option_of_bench_run(wobbly, tmp_path, monkeypatch):
    monkeypatch.setenv("COLUMNS", "250")
    code, out, _ = bench("run", "--help")
    assert code == 0 and "--wobble" in out and "How far trials wobble." in out and "--helpers" in out
    line = one_error_line(bench("run", "--planners", "t_over", "--wobble", "lots"))
    assert "Invalid value for '--wobble'" in line
    line = one_error_line(bench("run", "--planners", "t_over", "--world", "test_hills", "--wobble", "-1"))
    assert line == "error: wobble must be 0 to 2, got -1.0"


def test_resume_refuses_a_new_result_setting_and_takes_a_new_execution_setting(wobbly, tmp_path):
    (tmp_path / "exp.toml").write_text('planners = ["t_over"]\nworlds = ["test_hills"]\ntrials = 1\n'
                                       'time_limit = 1.0\nreference = "none"\njobs = 1\n')
    code, out, err = bench("run", str(tmp_path / "exp.toml"), "--wobble", "0.5", "--results-dir",
                           str(tmp_path / "r"), "--quiet")
    assert code == 0, err
    run_dir = Path(out.strip().splitlines()[-1].removeprefix("Results: ").strip())
    config = json.loads((run_dir / "config.json").read_text())
    assert (config["wobble"], config["helpers"]) == (0.5, 0)

    line = one_error_line(bench("run", "--resume", str(run_dir), "--wobble", "1.0"))
    assert line == (f"error: --resume takes the experiment from {run_dir}/config.json: drop --wobble "
                    "(start a new run to change the experiment)")
    code, out, err = bench("run", "--resume", str(run_dir), "--helpers", "2", "--quiet")
    assert code == 0 and "Nothing to resume: all 1 trials" in out, err
    config = json.loads((run_dir / "config.json").read_text())
    assert (config["wobble"], config["helpers"]) == (0.5, 2)  # the execution setting taken

    saved = experiment_from_dict({k: v for k, v in config.items() if k not in ("resolved", "inputs", "code")})
    registry = load_registry([FAULTY])
    with pytest.raises(ConfigError, match=r"the experiment changed \(wobble: 0\.5 in config\.json, 1\.5 now\)"):
        run_campaign(replace(saved, wobble=1.5), registry, tmp_path, resume=run_dir)
    assert run_campaign(replace(saved, helpers=5), registry, tmp_path, resume=run_dir).skipped == 1


def test_a_plain_result_setting_outside_resolved_is_compared_on_resume(tmp_path):
    """grace and validation_resolution are not in Campaign.resolved(): the declarations make the
    resume compare them with config.json all the same."""
    registry = load_registry([FAULTY])
    exp = Experiment(planners=(Entry("t_over"),), worlds=(Entry("test_hills"),), trials=1, time_limit=1.0,
                     reference="none", jobs=1)
    run_dir = run_campaign(exp, registry, tmp_path).run_dir
    with pytest.raises(ConfigError, match=r"experiment changed \(validation_resolution: 50\.0 in config\.json, 20\.0 now\)"):
        run_campaign(replace(exp, validation_resolution=20.0), registry, tmp_path, resume=run_dir)
    assert run_campaign(replace(exp, jobs=2), registry, tmp_path, resume=run_dir).skipped == 1


# -- the mechanism ------------------------------------------------------------------------------------
_VALUE = {int: "0", float: "1.0", str: "x"}


@pytest.mark.parametrize("opt", [o for s, o in run_options(Experiment) if s.role != EXECUTION],
                         ids=lambda o: o.names[0])
def test_resume_refuses_every_option_that_is_not_an_execution_setting(opt, tmp_path):
    """Even a value that reads as false (--seed 0, --trials 0) is refused, not silently dropped."""
    value = "a.b=1" if opt.assignments else _VALUE[opt.kind]
    line = one_error_line(bench("run", "--resume", str(tmp_path), opt.names[0], value))
    assert line == (f"error: --resume takes the experiment from {tmp_path}/config.json: drop {opt.names[0]} "
                    "(start a new run to change the experiment)")


@pytest.mark.parametrize("s", [s for s in declared(Experiment) if s.bounds is not None and s.kind is float],
                         ids=lambda s: s.name)
def test_a_bounded_number_refuses_nan_and_infinity(s):
    exp = Experiment(planners=(Entry("t_over"),))
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ConfigError) as info:
            replace(exp, **{s.name: bad}).validate()
        message = str(info.value)
        assert message.startswith(f"{s.label or s.name} must be ") and message.endswith(f", got {bad}")
        assert ";" not in message


@pytest.mark.parametrize(("change", "message"), [  # the words of the checks written before the declarations
    ({"trials": 0}, "trials must be >= 1, got 0"),
    ({"trials": 100_001}, "trials must be <= 100000, got 100001"),
    ({"time_limit": math.nan}, "time limit must be > 0 and <= 604800 seconds, got nan"),
    ({"max_iterations": 0}, "max iterations must be in 1..1000000000000, got 0"),
    ({"prepare_limit": 0.0}, "prepare_limit must be > 0 and <= 604800 seconds, got 0.0"),
    ({"seed": -1}, "seed must be >= 0, got -1"),
    ({"grace": -1.0}, "grace must be 0 to 3600 seconds, got -1.0"),
    ({"validation_resolution": 0.0}, "validation_resolution must be 0.01 to 1e6 metres, got 0.0"),
    ({"jobs": 2000}, "jobs must be 0 to 1024 (0: one per core), got 2000"),
    ({"clock": "x"}, "clock must be one of wall, cpu, got 'x'"),
    ({"limits": "strict"}, "limits must be one of report, enforce, got 'strict'"),
    ({"executor": "k8s"}, "unknown executor 'k8s'; use one of: local, dask"),
    ({"memory_limit_mb": math.inf}, "memory limit must be > 0 MB, got inf"),
    ({"start_time_s": math.inf}, "start_time_s must be a finite number of seconds (|t| <= 1e+12), got inf"),
    ({"name": ""}, "name must be 1 to 100 characters, got 0"),
    ({"reference": " "}, "reference must be a planner id or 'none', got ' '"),
    ({"time_limit": None}, "give a time limit, an iteration budget or a check budget"),
    ({"scheduler": "tcp://h:1"}, "a scheduler address needs the dask executor (--executor dask)"),
    ({"smoothers": ()}, 'smoothers must name at least one smoother (use ["none"] for the planner\'s own path)'),
])
def test_each_problem_reads_as_before(change, message):
    with pytest.raises(ConfigError) as info:
        replace(Experiment(planners=(Entry("t_over"),)), **change).validate()
    assert str(info.value) == message


def test_with_overrides_refuses_an_unknown_keyword_as_before():
    with pytest.raises(TypeError, match="unexpected keyword argument 'trails'"):
        with_overrides(Experiment(), trails=3)
    assert with_overrides(Experiment(), grace=2.0).grace == 2.0  # a plain setting by its name


def test_declaration_mistakes_are_caught_when_the_class_is_read():
    @dataclass(frozen=True)
    class TwoKeywords(Experiment):
        extra: int = setting(option("--extra", keyword="trials", help="clashes"), default=0)

    with pytest.raises(TypeError, match="two options have the keyword 'trials'"):
        declared(TwoKeywords)

    @dataclass(frozen=True)
    class Untyped(Experiment):
        extra: tuple[str, ...] = setting(option("--extra", help="a list"), default=())

    with pytest.raises(TypeError, match="option --extra needs kind=int, float or str"):
        declared(Untyped)
    with pytest.raises(ValueError, match="unknown setting role 'sometimes'"):
        setting(default=0, role="sometimes")
    with pytest.raises(TypeError, match="a default or a factory"):
        setting()
