"""Fair tuning: a planner's declared parameter space searched with Optuna over a training suite,
the chosen configuration evaluated on a held-out test suite (docs/tuning.md).

Every evaluation runs through the harness itself: the suite's worlds are built once, each
configuration's trials run in the campaign's isolated workers under the same budget as `bench
run`, their paths are re-checked with FCL and scored by the gap to the lattice optimum. The
score of a configuration is the mean gap over all its training runs; a run without a successful
path scores `failure_gap` (never dropped). Optuna's TPE sampler proposes the configurations, a
median pruner stops a configuration whose running mean, after each batch of problems, is worse
than the median of the earlier configurations at that batch, and the study lives in an SQLite
file in the study folder, so an interrupted study resumes where it stopped.

Reproducibility: configurations are scored one after another (the runs of one configuration in
parallel), and the sampler of the i-th finished configuration is seeded from (seed, i), so the
same seed gives the same configurations, the same scores and the same best parameters, also
across an interruption and resume, as long as the planner is deterministic under the budget
(ant colonies within their iteration budget are; a time-limited RRT* is not).
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import pandas as pd

from bench import storage
from bench.errors import ConfigError, UsageError
from bench.experiment import Entry, Experiment
from bench.params import Categorical, Distribution, Integer, Real
from bench.trial import Component, Trial

if TYPE_CHECKING:
    from bench.executor import LocalExecutor
    from bench.harness import Campaign
    from bench.registry import Registry
    from bench.worker import TrialRecord

STUDY_FILE = "study.db"
SETTINGS_FILE = "tune.json"
TRIALS_FILE = "trials.csv"
BEST_FILE = "best.json"
TEST_FILE = "test_summary.csv"
BASELINES_FILE = "baselines.csv"  # presets and defaults scored on the training suite
DEFAULT_FAILURE_GAP = 1.0  # a failed run scores as a path twice the optimum's cost
PRUNER_STARTUP = 5  # configurations scored in full before the pruner may stop one


@dataclass(frozen=True)
class TuneSettings:
    """What a tuning study is: the planner, the training suite, the budget and how runs are
    scored. `budget` counts configurations (Optuna trials), pruned ones included."""

    planner: str
    suite: str
    budget: int
    seed: int = 0
    trials_per_problem: int = 3
    test_suite: str | None = None
    test_trials: int = 5  # trials per problem of each configuration on the test suite
    batches: int = 4  # pruning checkpoints: the training problems in this many batches
    failure_gap: float = DEFAULT_FAILURE_GAP
    time_limit: float | None = 5.0
    max_iterations: int | None = None
    max_checks: int | None = None
    clock: str = "wall"
    jobs: int = 0

    def validate(self) -> None:
        problems = []
        if not 1 <= self.budget <= 100_000:
            problems.append(f"budget must be 1 to 100000 configurations, got {self.budget}")
        if not 1 <= self.trials_per_problem <= 1000:
            problems.append(f"trials per problem must be 1 to 1000, got {self.trials_per_problem}")
        if not 1 <= self.test_trials <= 1000:
            problems.append(f"test trials must be 1 to 1000, got {self.test_trials}")
        if not 1 <= self.batches <= 1000:
            problems.append(f"batches must be 1 to 1000, got {self.batches}")
        if not (self.failure_gap >= 0 and math.isfinite(self.failure_gap)):
            problems.append(f"failure gap must be a finite number >= 0, got {self.failure_gap}")
        if self.seed < 0:
            problems.append(f"seed must be >= 0, got {self.seed}")
        if problems:
            raise ConfigError("; ".join(problems))
        # the run budget, clock and jobs as `bench run` checks them, before any folder exists
        self.experiment(self.suite, "tune", (Entry(self.planner),), self.trials_per_problem).validate()

    def experiment(self, suite: str, name: str, planners: tuple[Entry, ...], trials: int) -> Experiment:
        """A harness experiment of these budgets on `suite` (metrics: the always-recorded ones)."""
        return Experiment(
            name=name, planners=planners, suite=suite, trials=trials, seed=self.seed,
            time_limit=self.time_limit, max_iterations=self.max_iterations,
            max_checks=self.max_checks, clock=self.clock, jobs=self.jobs, metrics=(),
        )


@dataclass
class TuneOutcome:
    study_dir: Path
    best_params: dict[str, Any]  # the tuned parameters (only those of the tuning space)
    best_value: float  # mean training gap of the best configuration
    trials: pd.DataFrame  # one row per configuration (Optuna trial)
    test: pd.DataFrame | None = None  # the test-suite table, when a test suite was given
    test_run: Path | None = None  # the harness results folder of the test evaluation
    notes: list[str] = field(default_factory=list)


class TuneInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) during a study: what finished is stored; `--resume` goes on."""

    def __init__(self, study_dir: Path, done: int, budget: int):
        super().__init__(f"{done} of {budget} configurations scored and stored in {study_dir}")
        self.study_dir = study_dir


# -- the tuning space ------------------------------------------------------------------------------
def tuning_space(registry: Registry, planner_id: str) -> dict[str, Distribution]:
    """The planner's declared space, checked against its parameters and their constraints."""
    if planner_id not in registry.planners:
        registry.make_planner(planner_id)  # raises the one-line "unknown planner" with hints
    cls = registry.planners[planner_id].load()
    space = dict(getattr(cls, "tuning_space", {}) or {})
    if not space:
        tunable = sorted(p for p, s in registry.planners.items() if getattr(s.load(), "tuning_space", None))
        raise ConfigError(f"planner {planner_id!r} declares no tuning space; tunable: {', '.join(tunable)}")
    names = set(cls.param_names())
    constraints = getattr(cls, "param_constraints", {})
    for name, dist in space.items():
        if name not in names:
            raise ConfigError(f"planner {planner_id!r}: tuning space names {name!r}, which is not a parameter")
        if not isinstance(dist, (Real, Integer, Categorical)):
            raise ConfigError(f"planner {planner_id!r}: tuning space of {name!r} must be a "
                              f"bench.params Real, Integer or Categorical, got {dist!r:.60}")
        values = dist.choices if isinstance(dist, Categorical) else (dist.low, dist.high)
        for value in values:
            if name in constraints and value is not None:
                try:
                    constraints[name].check(name, value)
                except UsageError as exc:
                    raise ConfigError(f"planner {planner_id!r}: tuning space of {name!r} leaves "
                                      f"its constraints: {exc}") from None
    return space


def optuna_distributions(space: dict[str, Distribution]) -> dict[str, Any]:
    from optuna import distributions as od

    out: dict[str, Any] = {}
    for name, d in space.items():
        if isinstance(d, Real):
            out[name] = od.FloatDistribution(float(d.low), float(d.high), log=d.log)
        elif isinstance(d, Integer):
            out[name] = od.IntDistribution(int(d.low), int(d.high), log=d.log)
        else:
            out[name] = od.CategoricalDistribution(list(d.choices))
    return out


def describe_space(space: dict[str, Distribution]) -> dict[str, str]:
    def one(d: Distribution) -> str:
        if isinstance(d, Categorical):
            return "one of " + ", ".join(repr(c) for c in d.choices)
        kind = "float" if isinstance(d, Real) else "integer"
        return f"{kind} in [{d.low:g}, {d.high:g}]" + (" (log scale)" if d.log else "")

    return {name: one(d) for name, d in space.items()}


# -- scoring runs through the harness ------------------------------------------------------------
def run_gap(row: dict[str, Any], failure_gap: float) -> float:
    """A run's score: its gap to the optimum when it succeeded, else `failure_gap`."""
    gap = row.get("gap_to_optimum")
    if not row.get("success") or gap is None or not math.isfinite(gap):
        return float(failure_gap)
    return float(gap)


class SuiteEvaluator:
    """One suite's campaign, prepared once: worlds built, reference optima solved, workers kept,
    so configuration after configuration runs on the same worlds in the same workers."""

    def __init__(self, settings: TuneSettings, registry: Registry, suite: str, folder: Path,
                 trials: int, guard: Any = None):
        from bench.harness import Runner, prepare_campaign, trial_seeds

        exp = settings.experiment(suite, folder.name, (Entry(settings.planner),), trials)
        self.campaign: Campaign = prepare_campaign(exp, registry)
        self.settings = settings
        self.folder = folder
        self.guard = guard  # bench.harness._InterruptGuard: a record is journaled whole
        folder.mkdir(parents=True, exist_ok=True)
        storage.write_json_atomic(folder / "schema.json", self.campaign.schema.to_json())
        self.seeds = trial_seeds(settings.seed, trials)
        self.executor = self._executor(registry)
        self.runner = Runner(self.campaign, folder)
        self.optimum = self.runner.references(self.executor)
        missing = sorted(name for name, v in self.optimum.items() if not math.isfinite(v))
        if missing:
            raise ConfigError(f"suite {self.campaign.suite.full_name}: no reference optimum for "
                              f"{missing[0]}, so its gaps cannot be scored")
        self.journal = storage.Journal(folder)

    def _executor(self, registry: Registry) -> LocalExecutor:
        from bench.executor import LocalExecutor

        ctx = self.campaign.context(self.folder)
        planners = dict(ctx.planners)
        worlds = ctx.worlds

        def resolve(trial: Trial) -> tuple[Any, Any]:  # in the worker: any configuration
            if trial.planner.name not in planners:
                planners[trial.planner.name] = registry.make_planner(trial.planner.id, **trial.planner.params)
            return worlds[trial.world.name], planners[trial.planner.name]

        ctx.resolve = resolve
        fresh_planner = self.campaign.planners[0].planner.capabilities.needs_fresh_process
        reference = self.campaign.reference.component.name if self.campaign.reference else None
        (self.folder / "logs").mkdir(exist_ok=True)
        return LocalExecutor(ctx, self.campaign.experiment.effective_jobs, self.campaign.limits,
                             lambda item: fresh_planner or item.trial.planner.name == reference,
                             None, self.folder / "logs")

    def component(self, params: dict[str, Any], label: str) -> Component:
        """The resolved planner component of a configuration (defaults filled in)."""
        from bench.harness import _plain_params

        planner = self.campaign.registry.make_planner(self.settings.planner, **params)
        return Component(self.settings.planner, _plain_params(planner.get_params()), label)

    def batches(self, n: int) -> list[list[Any]]:
        """The suite's problems in `n` batches, interleaved so each batch mixes worlds and strata."""
        worlds = self.campaign.worlds
        n = max(1, min(n, len(worlds)))
        return [worlds[b::n] for b in range(n)]

    def run(self, component: Component, problems: list[Any],
            on_record: Callable[[TrialRecord], None] | None = None) -> list[dict[str, Any]]:
        """Every trial of `component` on `problems` through the workers; the rows, in order."""
        from bench.worker import WorkItem

        c = self.campaign
        items = [WorkItem(Trial(pw.component, component, index, seed, c.budget, c.experiment.vehicle,
                                c.cost, pw.problem), self.optimum[pw.component.name])
                 for pw in problems for index, seed in enumerate(self.seeds, start=1)]
        rows: dict[str, dict[str, Any]] = {}

        def keep(record: TrialRecord) -> None:
            with self.guard.critical() if self.guard is not None else contextlib.nullcontext():
                self.journal.append_line(record.line)
            rows[record.row["run_key"]] = record.row
            if on_record is not None:
                on_record(record)

        self.executor.run(items, keep, self.journal.sync_if_due, keep_workers=True)
        return [rows[i.trial.key] for i in items if i.trial.key in rows]

    def close(self) -> None:
        self.executor.shutdown()
        self.journal.close()
        storage.finalize(self.folder)
        self.runner._drop_empty_logs()  # logs of runs killed before they wrote anything


# -- the study -------------------------------------------------------------------------------------
def _sampler(seed: int, finished: int) -> Any:
    """The sampler of the configuration after `finished` scored ones: seeded from both, so a
    resumed study proposes what the uninterrupted one would have."""
    import optuna

    state = int(np.random.SeedSequence(seed, spawn_key=(finished,)).generate_state(1)[0])
    return optuna.samplers.TPESampler(seed=state)


def _open_study(study_dir: Path, fresh: bool) -> Any:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage_url = f"sqlite:///{study_dir / STUDY_FILE}"
    pruner = optuna.pruners.MedianPruner(n_startup_trials=PRUNER_STARTUP, n_warmup_steps=0)
    if fresh:
        return optuna.create_study(study_name="tune", storage=storage_url, direction="minimize",
                                   pruner=pruner)
    study = optuna.load_study(study_name="tune", storage=storage_url, pruner=pruner)
    from optuna.trial import TrialState

    for stale in study.get_trials(deepcopy=False, states=(TrialState.RUNNING, TrialState.WAITING)):
        study.tell(stale.number, state=TrialState.FAIL)  # cut off by an interruption: re-proposed
    return study


def _finished(study: Any) -> int:
    from optuna.trial import TrialState

    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)))


def _settings_record(settings: TuneSettings, space: dict[str, Distribution], train: Any,
                     test: Any) -> dict[str, Any]:
    return {
        "settings": asdict(settings),
        "tuning_space": describe_space(space),
        "train_suite": {"name": train.full_name, "problems": [p.hash for p in train.problems]},
        "test_suite": None if test is None else {"name": test.full_name,
                                                  "problems": [p.hash for p in test.problems]},
        "failure_gap": settings.failure_gap,
        "pruner": f"MedianPruner(n_startup_trials={PRUNER_STARTUP}, n_warmup_steps=0) after each "
                  f"of {settings.batches} batches",
        "sampler": "TPESampler, seeded per configuration from (seed, configurations scored)",
    }


def load_settings(study_dir: Path) -> TuneSettings:
    """The settings a study folder was made with."""
    saved = storage.read_json(study_dir / SETTINGS_FILE)
    if not saved or not (study_dir / STUDY_FILE).is_file():
        raise UsageError(f"{study_dir} is not a tuning study (it lacks {SETTINGS_FILE} or {STUDY_FILE})")
    try:
        return TuneSettings(**saved["settings"])
    except (KeyError, TypeError) as exc:
        raise UsageError(f"{study_dir / SETTINGS_FILE} is not a study's settings ({exc})") from None


def tune(
    settings: TuneSettings,
    registry: Registry,
    results_root: Path = Path("results"),
    on_trial: Callable[[dict[str, Any]], None] | None = None,
) -> TuneOutcome:
    """A new study in a new folder under `results_root`, then (with a test suite) the test."""
    from bench.suites import resolve_suite, save_suite

    settings.validate()
    space = tuning_space(registry, settings.planner)
    train = resolve_suite(settings.suite)
    test = None if settings.test_suite is None else resolve_suite(settings.test_suite)
    if test is not None:
        shared = {p.hash for p in train.problems} & {p.hash for p in test.problems}
        if test.full_name == train.full_name or shared:
            raise ConfigError(f"the test suite {test.full_name} shares problems with the training "
                              f"suite {train.full_name}: use a held-out suite (e.g. small-test)")
    study_dir = storage.new_run_dir(results_root, f"tune-{settings.planner}")
    (study_dir / "train").mkdir()
    save_suite(train, study_dir / "train" / "suite.toml")  # what a resume reads, not the name
    if test is not None:
        save_suite(test, study_dir / "test_suite.toml")
        settings = replace(settings, test_suite=str(study_dir / "test_suite.toml"))
    settings = replace(settings, suite=str(study_dir / "train" / "suite.toml"))
    storage.write_json_atomic(study_dir / SETTINGS_FILE, _settings_record(settings, space, train, test))
    _open_study(study_dir, fresh=True)
    return _run_study(study_dir, settings, space, registry, on_trial)


def resume_tune(
    study_dir: Path,
    registry: Registry,
    budget: int | None = None,
    on_trial: Callable[[dict[str, Any]], None] | None = None,
) -> TuneOutcome:
    """Go on with the study in `study_dir`, up to `budget` configurations (default: its own)."""
    settings = load_settings(study_dir)
    # the study's own copies of its suites, wherever the study folder is now
    test_copy = study_dir / "test_suite.toml"
    settings = replace(settings, suite=str(study_dir / "train" / "suite.toml"),
                       test_suite=str(test_copy) if settings.test_suite is not None else None)
    if budget is not None and budget != settings.budget:
        done = _finished(_open_study(study_dir, fresh=False))
        if budget < done:
            raise UsageError(f"{study_dir} has already scored {done} configurations: give a "
                             f"--budget of at least {done}")
        settings = replace(settings, budget=budget)
        settings.validate()
        record = storage.read_json(study_dir / SETTINGS_FILE)
        record["settings"]["budget"] = budget
        storage.write_json_atomic(study_dir / SETTINGS_FILE, record)
    return _run_study(study_dir, settings, tuning_space(registry, settings.planner), registry, on_trial)


def _run_study(study_dir: Path, settings: TuneSettings, space: dict[str, Distribution],
               registry: Registry, on_trial: Callable[[dict[str, Any]], None] | None) -> TuneOutcome:
    from bench.harness import _InterruptGuard

    study = _open_study(study_dir, fresh=False)
    need_baselines = not (study_dir / BASELINES_FILE).is_file()
    if _finished(study) < settings.budget or need_baselines:
        guard = _InterruptGuard()  # Ctrl-C, SIGTERM, SIGHUP: between two journal records
        evaluator = None
        with guard.installed():
            try:
                evaluator = SuiteEvaluator(settings, registry, settings.suite, study_dir / "train",
                                           settings.trials_per_problem, guard)
                if need_baselines:
                    baselines = score_baselines(settings, registry, evaluator)
                    baselines.to_csv(study_dir / BASELINES_FILE, index=False)
                _optimise(study, settings, space, evaluator, on_trial)
            except KeyboardInterrupt:
                raise TuneInterrupted(study_dir, _finished(study), settings.budget) from None
            finally:
                if evaluator is not None:
                    evaluator.close()
    table = trials_table(study, space)
    table.to_csv(study_dir / TRIALS_FILE, index=False)
    best = study.best_trial
    best_params = {k: best.params[k] for k in space}
    storage.write_json_atomic(study_dir / BEST_FILE, {
        "planner": settings.planner, "params": best_params, "configuration": best.number,
        "mean_train_gap": best.value, "train_runs": best.user_attrs.get("runs"),
    })
    outcome = TuneOutcome(study_dir, best_params, float(best.value), table)
    if settings.test_suite is not None:
        try:
            outcome.test_run, outcome.test = evaluate_on_test(settings, registry, study_dir, best_params)
        except KeyboardInterrupt:
            raise TuneInterrupted(study_dir, _finished(study), settings.budget) from None
    return outcome


def score_baselines(settings: TuneSettings, registry: Registry, evaluator: SuiteEvaluator) -> pd.DataFrame:
    """The presets and the defaults scored on the training suite, with the same runs and score
    as every configuration of the study (for comparison only: the sampler never sees them)."""
    rows = []
    for entry in configurations(registry, settings.planner, {})[:-1]:
        component = evaluator.component(entry.params, entry.name)
        runs = evaluator.run(component, [pw for batch in evaluator.batches(settings.batches) for pw in batch])
        gaps = [run_gap(r, settings.failure_gap) for r in runs]
        rows.append({"configuration": entry.name, "mean_gap": float(np.mean(gaps)), "runs": len(gaps),
                     "successes": sum(bool(r["success"]) for r in runs)})
    return pd.DataFrame(rows)


def _optimise(study: Any, settings: TuneSettings, space: dict[str, Distribution],
              evaluator: SuiteEvaluator, on_trial: Callable[[dict[str, Any]], None] | None) -> None:
    from optuna.trial import TrialState

    distributions = optuna_distributions(space)
    batches = evaluator.batches(settings.batches)
    while (done := _finished(study)) < settings.budget:
        study.sampler = _sampler(settings.seed, done)
        trial = study.ask(distributions)
        params = dict(trial.params)
        component = evaluator.component(params, f"{settings.planner}#{trial.number}")
        t0 = time.perf_counter()
        gaps: list[float] = []
        successes = 0
        state = TrialState.COMPLETE
        for step, batch in enumerate(batches):
            rows = evaluator.run(component, batch)
            gaps += [run_gap(r, settings.failure_gap) for r in rows]
            successes += sum(bool(r["success"]) for r in rows)
            trial.report(float(np.mean(gaps)), step)
            if step < len(batches) - 1 and trial.should_prune():
                state = TrialState.PRUNED
                break
        value = float(np.mean(gaps))
        trial.set_user_attr("runs", len(gaps))
        trial.set_user_attr("successes", successes)
        trial.set_user_attr("seconds", time.perf_counter() - t0)
        if state is TrialState.PRUNED:
            study.tell(trial, state=TrialState.PRUNED)
        else:
            study.tell(trial, value)
        info = {"configuration": trial.number, "done": done + 1, "budget": settings.budget,
                "value": value, "runs": len(gaps), "successes": successes,
                "pruned": state is TrialState.PRUNED, "params": params}
        if on_trial is not None:
            on_trial(info)


def trials_table(study: Any, space: dict[str, Distribution]) -> pd.DataFrame:
    """One row per configuration: number, state, mean training gap, runs, and its parameters."""
    rows = []
    for t in study.get_trials(deepcopy=False):
        rows.append({"configuration": t.number, "state": t.state.name.lower(),
                     "mean_gap": t.value if t.value is not None else
                     (t.intermediate_values[max(t.intermediate_values)] if t.intermediate_values else math.nan),
                     "runs": t.user_attrs.get("runs", 0), "successes": t.user_attrs.get("successes", 0),
                     "seconds": t.user_attrs.get("seconds", math.nan),
                     **{k: t.params.get(k) for k in space}})
    return pd.DataFrame(rows)


# -- the held-out evaluation ----------------------------------------------------------------------
def configurations(registry: Registry, planner_id: str, tuned: dict[str, Any]) -> list[Entry]:
    """What the test suite compares: the planner's presets (literature values), its shipped
    defaults, and the tuned configuration, labelled `<planner>:<name>`."""
    cls = registry.planners[planner_id].load()
    entries = [Entry(planner_id, dict(params), f"{planner_id}:{name}")
               for name, params in (getattr(cls, "presets", {}) or {}).items()]
    entries.append(Entry(planner_id, {}, f"{planner_id}:defaults"))
    entries.append(Entry(planner_id, dict(tuned), f"{planner_id}:tuned"))
    return entries


def evaluate_on_test(settings: TuneSettings, registry: Registry, study_dir: Path,
                     tuned: dict[str, Any]) -> tuple[Path, pd.DataFrame]:
    """Presets, defaults and the tuned configuration on the test suite, through `bench run`'s
    campaign: a normal results folder in the study folder (`bench report` reads it), resumed
    when it was cut short, made anew when the tuned configuration changed (a longer study)."""
    from bench.harness import run_campaign

    assert settings.test_suite is not None
    record = storage.read_json(study_dir / SETTINGS_FILE) or {}
    entries = configurations(registry, settings.planner, tuned)
    exp = settings.experiment(settings.test_suite, "test", tuple(entries), settings.test_trials)
    previous = study_dir / record["test_run"] if record.get("test_run") else None
    outcome = None
    if previous is not None and (previous / storage.JOURNAL).exists():
        try:
            outcome = run_campaign(exp, registry, study_dir, previous)
        except ConfigError:  # a different experiment now (a longer study tuned anew)
            outcome = None
    if outcome is None:
        outcome = run_campaign(exp, registry, study_dir)
    record["test_run"] = outcome.run_dir.name  # inside the study folder
    storage.write_json_atomic(study_dir / SETTINGS_FILE, record)
    trials = storage.load_trials(outcome.run_dir)
    table = summary_table(trials, [e.name for e in entries], settings.failure_gap)
    train = dict(pd.read_csv(study_dir / BASELINES_FILE)[["configuration", "mean_gap"]].itertuples(index=False))
    train[f"{settings.planner}:tuned"] = (storage.read_json(study_dir / BEST_FILE) or {}).get("mean_train_gap")
    table["train_mean_gap"] = [train.get(name, math.nan) for name in table["configuration"]]
    table.to_csv(study_dir / TEST_FILE, index=False)
    return outcome.run_dir, table


def summary_table(trials: pd.DataFrame, order: list[str], failure_gap: float) -> pd.DataFrame:
    """Per configuration on the test suite: runs, successes, the mean gap with failures scored
    `failure_gap` (the tuning objective), the median gap and the mean gap of successful runs, and
    the paired comparison with the defaults (same problem and trial seed)."""
    from scipy.stats import wilcoxon

    t = trials.copy()
    records = cast("list[dict[str, Any]]", t.to_dict("records"))  # its column names are strings
    t["score"] = [run_gap(r, failure_gap) for r in records]
    defaults = next((name for name in order if name.endswith(":defaults")), None)
    base = t[t["planner"] == defaults].set_index(["problem", "seed"])["score"] if defaults else None
    rows = []
    for name in order:
        g = t[t["planner"] == name]
        ok = g[g["success"].astype(bool)]
        row = {"configuration": name, "problems": int(g["problem"].nunique()), "runs": len(g),
               "successes": int(len(ok)), "mean_gap": float(g["score"].mean()),
               "median_gap": float(g["score"].median()),
               "mean_gap_successful": float(ok["gap_to_optimum"].mean()) if len(ok) else math.nan,
               "better_than_defaults": math.nan, "worse_than_defaults": math.nan,
               "wilcoxon_p_vs_defaults": math.nan}
        if base is not None and name != defaults:
            paired = g.set_index(["problem", "seed"])["score"].align(base, join="inner")
            diff = (paired[0] - paired[1]).to_numpy(float)
            row["better_than_defaults"] = int((diff < -1e-12).sum())
            row["worse_than_defaults"] = int((diff > 1e-12).sum())
            if np.any(np.abs(diff) > 1e-12):
                row["wilcoxon_p_vs_defaults"] = float(wilcoxon(diff, zero_method="wilcox").pvalue)
        rows.append(row)
    return pd.DataFrame(rows)
