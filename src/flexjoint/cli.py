"""The ``flexjoint`` command line.

Exit codes: 0 success; 1 a simulation was refused or diverged; 2 bad input
(unknown scenario, invalid file, out-of-range value); 130 interrupted (Ctrl-C).
Errors go to stderr as one line, never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import logging
import math
import sys
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from ._io import printable, quote
from ._version import __version__
from .errors import DesignError, FlexjointError, ParameterError, ScenarioError
from .scenario_files import preset_description, preset_names

if TYPE_CHECKING:
    from .scenario import Scenario

BUILT_IN_CONTROLLERS = "eid,pd,fl,fl-oracle,eso,smc"
"""The help's list of ``compare``'s default controllers (a test checks it against the
registry, which ``--help`` does not import)."""
BASELINE_TUNING = {"budget": 200, "seed": 0}
"""``compare --tune-baselines``' defaults: evaluations per baseline, seed."""

EXIT_OK, EXIT_FAILED_RUN, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as the tool's one-line errors (exit 2), no usage block."""

    def error(self, message: str) -> NoReturn:
        raise FlexjointError(f"{printable(message)} (see flexjoint --help)")


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults shown after each option (none where an option has none, or its help says
    what it defaults to); the example epilogs kept as written."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None:
            return action.help
        return super()._get_help_string(action)


EXAMPLES = {
    "scenarios": "flexjoint scenarios",
    "design": "flexjoint design position-4096 --json",
    "simulate": "flexjoint simulate position-4096 --out results/run",
    "compare": "flexjoint compare paper-position --controllers eid,pd --out results/cmp",
    "analyze": "flexjoint analyze paper-position --out results/analysis",
    "tune": "flexjoint tune paper-tracking --budget 200 --out results/tuned",
    "montecarlo": "flexjoint montecarlo position-4096 --runs 1000 --seed 1 --out results/mc",
    "export": "flexjoint export position-4096 --sample-time 1e-3 --out results/ctrl",
    "reproduce": "flexjoint reproduce --out results",
    "identify": "flexjoint identify rig.csv --out results/identified --like position-4096",
    "excite": "flexjoint excite position-4096 --out results/experiment",
}


def _command(sub: argparse._SubParsersAction, name: str, text: str) -> argparse.ArgumentParser:
    parser: argparse.ArgumentParser = sub.add_parser(
        name,
        help=text,
        description=text[0].upper() + text[1:] + ".",
        epilog=f"example:\n  {EXAMPLES[name]}",
        formatter_class=_Formatter,
    )
    return parser


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="flexjoint",
        description="EID control of uncertain flexible-joint manipulators (position-only).",
        epilog="Run 'flexjoint COMMAND --help' for a command's options and an example.",
    )
    parser.add_argument("--version", action="version", version=f"flexjoint {__version__}")
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=_Parser
    )
    _command(sub, "scenarios", "list the shipped scenario presets")
    design = _command(sub, "design", "design the controller and print its certificate")
    design.add_argument("scenario", help="preset name or path to a scenario TOML file")
    design.add_argument("--json", action="store_true", help="print one JSON object")
    sim = _command(sub, "simulate", "simulate a scenario and print its metrics")
    sim.add_argument("scenario", help="preset name or path to a scenario TOML file")
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.add_argument("--out", type=Path, help="write timeseries.csv, metrics.json and a figure")
    sim.add_argument(
        "--sample-time",
        type=float,
        metavar="TS",
        help="run the controller as a digital loop at TS seconds (e.g. 1e-3)",
    )
    sim.add_argument(
        "--after",
        type=float,
        metavar="T",
        help="start of the metrics window, s (default: the scenario's [metrics] after)",
    )
    sim.add_argument(
        "--allow-uncertified",
        action="store_true",
        help="simulate even if the design fails its stability certificate",
    )
    cmp = _command(
        sub, "compare", "run EID and the baselines on one scenario, perturbed and nominal"
    )
    cmp.add_argument("scenario", help="preset name or path to a scenario TOML file")
    cmp.add_argument(
        "--controllers",
        help=f"comma-separated registered controllers (default: all, {BUILT_IN_CONTROLLERS}; "
        "an arm adds eid-no-estimate, EID without its estimate)",
    )
    cmp.add_argument("--json", action="store_true", help="print one JSON object")
    cmp.add_argument("--out", type=Path, help="write comparison.md/.csv/.json and comparison.png")
    cmp.add_argument(
        "--tune-baselines",
        action="store_true",
        help="tune each baseline with EID's tuner (flexjoint tune's cost, plants and "
        "constraints) before comparing",
    )
    # None: not given (refused without --tune-baselines); the defaults are BASELINE_TUNING's
    cmp.add_argument("--budget", type=int, help="evaluations per baseline (--tune-baselines; "
                     f"default {BASELINE_TUNING['budget']})")  # fmt: skip
    cmp.add_argument("--seed", type=int, help="seed of the baselines' search (--tune-baselines; "
                     f"default {BASELINE_TUNING['seed']})")  # fmt: skip
    cmp.add_argument("--robust", action="store_true",
                     help="score the worst plant, as tune --robust (--tune-baselines)")  # fmt: skip
    cmp.add_argument("--torque-noise", type=float,
                     help="as tune --torque-noise, N·m (--tune-baselines)")  # fmt: skip
    ana = _command(sub, "analyze", "figures of why the EID design works (GF, poles, ...)")
    ana.add_argument("scenario", help="preset name or path to a scenario TOML file")
    ana.add_argument("--out", type=Path, default=Path("results/analysis"), help="output folder")
    tune = _command(sub, "tune", "search a better EID design under its certificate")
    tune.add_argument("scenario", help="preset name or path to a scenario TOML file")
    tune.add_argument("--budget", type=int, default=400, help="evaluations")
    tune.add_argument("--seed", type=int, default=0, help="seed of the search and plants")
    tune.add_argument("--out", type=Path, default=Path("results/tuned"), help="output folder")
    tune.add_argument(
        "--torque-tolerance",
        type=float,
        default=0.0,
        help="allowed excess of peak torque over the scenario's design, a fraction",
    )
    tune.add_argument(
        "--robust",
        action="store_true",
        help="score the worst plant (the box's corners too) instead of the mean",
    )
    tune.add_argument(
        "--torque-noise",
        type=float,
        default=math.inf,
        help="largest std of the torque over the last 10 s on the scenario's plant, N·m",
    )
    mc = _command(sub, "montecarlo", "simulate many plants from the scenario's [uncertainty] box")
    mc.add_argument("scenario", help="preset name or path to a scenario TOML file")
    mc.add_argument("--runs", type=int, required=True, help="number of runs")
    mc.add_argument("--seed", type=int, default=0, help="seed of the draws")
    mc.add_argument(
        "--design", choices=("uniform", "lhs", "corners"), default="lhs", help="sampling design"
    )
    mc.add_argument(
        "--out", type=Path, default=Path("results/montecarlo"), help="results directory"
    )
    mc.add_argument("--workers", type=int, help="compiled threads (default: one per core)")
    mc.add_argument("--resume", action="store_true", help="complete an interrupted study")
    mc.add_argument("--chunk-size", type=int, default=None,
                    help="runs per chunk (default 500; an arm 200, a digital arm 100)")
    where = mc.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask cluster")
    where.add_argument("--dask-local", type=int, metavar="N", help="start a local Dask cluster")
    exp = _command(sub, "export", "write the scenario's digital controller as dependency-free C99")
    exp.add_argument("scenario", help="preset name or path to a scenario TOML file")
    exp.add_argument(
        "--sample-time",
        type=float,
        metavar="TS",
        help="sample time of the loop, s (default: the scenario's [controller] sample_time)",
    )
    exp.add_argument("--out", type=Path, required=True, help="new or empty output folder")
    exp.add_argument(
        "--name", default="fj", help="prefix of the C identifiers (fj gives fj_step, ...)"
    )
    exc = _command(sub, "excite", "design an identification experiment for the rig")
    exc.add_argument("scenario", help="preset name or path to a single-link scenario file")
    exc.add_argument("--out", type=Path, required=True, help="new or empty output folder")
    exc.add_argument("--duration", type=float, default=40.0, help="length of the log, s")
    exc.add_argument("--amplitude", type=float, metavar="A",
                     help="RMS of the reference, rad, before the limits lower it (default 0.3)")
    ident = _command(sub, "identify", "identify the model from a rig's log of angles and torque")
    ident.add_argument("log", type=Path, help="CSV with a header row holding t, q, theta, tau")
    ident.add_argument("--out", type=Path, required=True, help="output folder")
    ident.add_argument("--like", default="position-4096",
                       help="the preset whose task plant.toml keeps (default position-4096)")
    ident.add_argument("--columns", metavar="MAP",
                       help="header names of t, q, theta, tau where they differ: q=link,...")
    ident.add_argument("--units", choices=("rad", "deg", "counts"), default="rad",
                       help="of the angle columns")
    ident.add_argument("--counts-per-revolution", type=int, metavar="N",
                       help="encoder counts per turn, for --units counts")
    ident.add_argument("--gravity", type=float, metavar="G",
                       help="g in m/s², for m = mgL/(g L) (default: the --like preset's)")
    rep = _command(sub, "reproduce", "reproduce the paper's two simulations")
    rep.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``flexjoint`` command; returns the exit code.

    Errors are one printable line on stderr. Warnings of the libraries
    underneath are collected and, if the command succeeds, reported once each
    in one line; a failed command reports its error only.
    """
    handler = logging.StreamHandler(sys.stderr)  # the compile notices (sim.compilation)
    handler.setFormatter(logging.Formatter("flexjoint: %(message)s"))
    log = logging.getLogger("flexjoint")
    log.addHandler(handler)
    level = log.level
    log.setLevel(logging.INFO)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            code = _run(argv)
    finally:
        log.removeHandler(handler)
        log.setLevel(level)
    if code == EXIT_OK:
        seen = set()
        for w in caught:
            text = f"flexjoint: warning: {printable(str(w.message))}"
            if text not in seen:
                seen.add(text)
                print(text, file=sys.stderr)
    return code


def _run(argv: Sequence[str] | None) -> int:
    try:
        args = _parser().parse_args(argv)
        return _dispatch(args)
    except (FlexjointError, DesignError) as exc:
        _error(str(exc))
        return EXIT_BAD_INPUT
    except OSError as exc:
        _error(f"{exc.strerror or exc} ({quote(exc.filename) if exc.filename else 'no file'})")
        return EXIT_BAD_INPUT
    except ArithmeticError as exc:  # overflow of an extreme value the checks let through
        _error(
            f"a computation overflowed ({type(exc).__name__}: {exc}); a parameter is far "
            "outside a physical range"
        )
        return EXIT_BAD_INPUT
    except MemoryError:
        _error("out of memory: lower duration, runs or the sampling rate")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return _interrupted()
    except SystemError as exc:  # Ctrl-C inside a compiled kernel surfaces as this
        if isinstance(exc.__cause__ or exc.__context__, KeyboardInterrupt):
            return _interrupted()
        raise


def _error(message: str) -> None:
    print(f"flexjoint: error: {printable(message)}", file=sys.stderr)


def _interrupted() -> int:
    print("flexjoint: interrupted (a study continues with --resume)", file=sys.stderr)
    return EXIT_INTERRUPTED


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "scenarios":
        return _scenarios()
    if args.command == "design":
        return _design(args.scenario, args.json)
    if args.command == "simulate":
        return _simulate(
            args.scenario, args.json, args.out, args.allow_uncertified, args.sample_time,
            args.after,
        )
    if args.command == "compare":
        return _compare(args)
    if args.command == "analyze":
        return _analyze(args.scenario, args.out)
    if args.command == "tune":
        return _tune(args.scenario, args.budget, args.seed, args.out, args.torque_tolerance,
                     args.robust, args.torque_noise)
    if args.command == "montecarlo":
        return _montecarlo(args)
    if args.command == "export":
        return _export(args.scenario, args.sample_time, args.out, args.name)
    if args.command == "identify":
        return _identify(args)
    if args.command == "excite":
        return _excite(args)
    return _reproduce(args.out)


def _excite(args: argparse.Namespace) -> int:
    """Design and write the identification experiment of ``args.scenario``."""
    import numpy as np

    from .analysis.excitation import design_experiment
    from .export.c_export import check_out
    from .report.excitation import write_experiment

    check_out(args.out)
    scenario = _link_scenario(args.scenario, "excite",
                              "designs one joint's experiment (the identified model is a single "
                              "link); an arm's joints are identified one at a time")
    experiment = design_experiment(scenario, args.duration, args.amplitude)
    written = write_experiment(experiment, args.scenario, args.out)
    pd, ref, m = experiment.pd, experiment.reference, experiment.margins
    run = experiment.nominal_run
    print(f"PD kp = {pd.kp:.4g} N·m/rad, kd = {pd.kd:.4g} N·m·s/rad (bandwidth "
          f"{experiment.bandwidth:.3g} rad/s): phase margin {m.phase_margin:.1f}° at the plant "
          f"input, delay margin {m.delay_margin * 1e3:.0f} ms")
    print(f"multisine: {ref.tones} tones {ref.lowest:.3g}-{ref.highest:.3g} Hz, "
          f"{ref.amplitude:.3g} rad RMS, {ref.fade_in:g} s fade-in; on the nominal model "
          f"|τ| <= {np.max(np.abs(run.tau)):.3g} N·m, q in [{run.q.min():.3g}, "
          f"{run.q.max():.3g}] rad")
    print(f"condition number of the regressor {experiment.condition_number:.3g}")
    print(f"wrote {args.out / written[0]}, {', '.join(written[1:])}")
    print(f"next: flexjoint simulate {args.out / 'experiment.toml'} --out run, then flexjoint "
          "identify run/timeseries.csv --columns q=q_measured,theta=theta_measured")
    return 0


def _identify(args: argparse.Namespace) -> int:
    """Identify the model from ``args.log``; nothing is written on bad input."""
    from .analysis.identify import PARAMETER_UNITS, PARAMETERS, identify
    from .analysis.log_file import parse_columns, read_log
    from .report.identification import write_identification
    from .scenario_files import read_scenario_text

    read_scenario_text(args.like)  # an unknown preset fails before the fit
    if args.gravity is not None and not (math.isfinite(args.gravity) and args.gravity > 0):
        raise ParameterError(f"--gravity must be a positive number of m/s², got {args.gravity}")
    log = read_log(args.log, parse_columns(args.columns), args.units, args.counts_per_revolution)
    result = identify(log)
    written = write_identification(result, args.out, args.like, args.gravity, str(args.log))
    for name in PARAMETERS:
        print(f"{name:>14} = {result.values[name]:.6g} ± {result.std[name]:.2g} "
              f"{PARAMETER_UNITS[name]}")
    print(f"condition number {result.condition_number:.3g}; RMS residual "
          f"{result.rms['q'] * 1e3:.3g} mrad (q), {result.rms['theta'] * 1e3:.3g} mrad (θ); "
          f"{result.samples} samples")
    print(f"wrote {args.out / written[0]}, {', '.join(written[1:])}")
    return 0


def load_scenario(name_or_path: str | Path) -> Scenario:
    """:func:`flexjoint.scenario_files.load_scenario`, imported when a command needs it."""
    from .scenario_files import load_scenario as load

    return load(name_or_path)


def _link_scenario(name_or_path: str | Path, command: str, reason: str) -> Scenario:
    """A single-link scenario for ``flexjoint command``; an arm file is refused with
    ``reason``."""
    scenario = load_scenario(name_or_path)
    if scenario.is_arm:
        raise ScenarioError(f"{scenario.name}: flexjoint {command} {reason}")
    return scenario


def _scenarios() -> int:
    for name in preset_names():
        print(f"{name:20s} {preset_description(name)}")
    return EXIT_OK


def design_summary(scenario_name: str) -> dict[str, object]:
    """The JSON object of ``flexjoint design``
    (:func:`flexjoint.report.design_summary.design_summary`)."""
    from .report.design_summary import design_summary as summary

    return summary(load_scenario(scenario_name))


def _design(scenario_name: str, as_json: bool) -> int:
    """Exit 0 whether or not the design is certified: the verdict is the output."""
    from .report.design_summary import design_lines

    summary = design_summary(scenario_name)
    print(json.dumps(summary) if as_json else "\n".join(design_lines(summary)))
    return EXIT_OK


def _metrics_window(after: float | None) -> float | None:
    """``--after``, checked: a finite time of at least 0 s, or None (the scenario's)."""
    if after is not None and not (math.isfinite(after) and after >= 0.0):
        raise FlexjointError(f"--after must be a finite time >= 0 s, got {after!r}")
    return after


def _simulate(
    scenario_name: str,
    as_json: bool,
    out: Path | None,
    allow: bool,
    sample_time: float | None = None,
    after: float | None = None,
) -> int:
    from .report.run import simulation_run, write_run

    after = _metrics_window(after)
    scenario = load_scenario(scenario_name)
    if after is not None:  # the window is read by the metrics only: the run is the same
        scenario = dataclasses.replace(scenario, metrics_after=after)
    override = True if allow else None
    with _arm_sample_bar(scenario.name) as progress:
        result, baseline, summary = simulation_run(scenario, sample_time, override, progress)
    if not result.t.size:
        refused = scenario.is_arm and result.status.value == "refused"
        hint = " (--allow-uncertified runs it)" if refused else ""
        print(f"flexjoint: {printable(result.message)}{hint}", file=sys.stderr)
        if as_json:
            print(json.dumps({"status": result.status.value, "message": result.message}))
        return EXIT_FAILED_RUN
    if out is not None:
        write_run(scenario, result, out, "response", baseline=baseline, summary=summary)
    if as_json:
        print(json.dumps(summary))
    else:
        _print_run(scenario, result, summary)
        if out is not None:
            print(f"wrote {out / 'timeseries.csv'}, metrics.json and response.png")
    if not result.ok:
        print(f"flexjoint: {result.message}", file=sys.stderr)
        return EXIT_FAILED_RUN
    return EXIT_OK


def _print_run(scenario: Scenario, result: Any, summary: dict[str, Any]) -> None:
    """``flexjoint simulate``'s text: a link's metrics table, an arm's line a joint, and a
    digital loop's settings and counts."""
    from .sim.result import Status

    print(f"{scenario.name}: {result.status.value} {result.message}".rstrip())
    if not scenario.is_arm:
        if result.status is Status.OK:  # a failed run has no performance to show
            metrics = result.metrics(after=scenario.metrics_after, band=scenario.settling_band)
            for _, label, unit, value in metrics.table_rows():
                print(f"  {label.replace(chr(92), ''):34s} {value} {unit}")
        if "sample_time" in summary:
            print(f"  {'sample_time':20s} {summary['sample_time']:.6g} s")
            if "discretization" in summary:
                delay = "yes" if summary["computation_delay"] else "no"
                print(f"  {'discretization':20s} {summary['discretization']}, computation "
                      f"delay {delay}")  # fmt: skip
            for key, count in summary["events"].items():
                print(f"  {'events.' + key:20s} {count}")
        return
    for i, joint in enumerate(summary["joints"]):
        m = joint["metrics"]
        without = joint.get("max_error_after_without_estimate")
        print(
            f"  joint {i + 1}: settling {_number(m['settling_time'], 's')}, max |e| after "
            f"{scenario.metrics_after:g} s {_number(m['max_error_after'], 'rad')}"
            + (f" (without the EID estimate {_number(without, 'rad')})" if without else "")
            + ", "
            + f"peak |tau| {_number(m['peak_torque'], 'N·m')}, "
            + (f"torque noise after {scenario.metrics_after:g} s "
               f"{_number(joint['torque_noise_after'], 'N·m')}, "
               if "torque_noise_after" in joint else "")
            + f"{'meets' if joint['meets_specification'] else 'misses'} the specification"
        )
    if "sample_time" in summary:
        counts = summary["counts_per_revolution"]
        print(f"  sample_time {summary['sample_time']:g} s, discretization "
              f"{summary['discretization']}, computation delay "
              f"{'yes' if summary['computation_delay'] else 'no'}, encoders "
              f"{f'{counts} counts' if counts else 'exact'}, replaced readings "
              f"{summary['replaced_readings']}")


ARM_BAR_SAMPLES = 50_000
"""Digital arm runs this long (about a second of the compiled loop) show a progress bar."""


@contextlib.contextmanager
def _arm_sample_bar(name: str) -> Iterator[Callable[[int, int], None]]:
    """``progress(done, total)`` for a digital arm run: a bar on stderr from the first
    call when the run has :data:`ARM_BAR_SAMPLES` or more, so a refused, short or
    continuous run shows none."""
    from tqdm import tqdm

    bars: list[tqdm[Any]] = []

    def progress(done: int, total: int) -> None:
        if total < ARM_BAR_SAMPLES:
            return
        if not bars:
            desc = f"{name}: digital loop"
            bars.append(tqdm(total=total, unit="sample", desc=desc, file=sys.stderr))
        elif done < bars[0].n:  # the next of several runs
            bars[0].reset(total)
        bars[0].update(done - bars[0].n)

    try:
        yield progress
    finally:
        for bar in bars:
            bar.close()


def _number(value: object, unit: str) -> str:
    """``value`` with its unit, or "n/a" (no unit) where the JSON holds none."""
    return f"{value:.4g} {unit}" if isinstance(value, float) else "n/a"


def _compare(args: argparse.Namespace) -> int:
    """Exit 0 even if a controller diverges: that is a finding, shown in its status."""
    from .analysis.compare import compare, comparison_names, parse_controllers
    from .report.compare import markdown_table, refusals, summary, write_comparison
    from .report.tuned_baselines import tuning_lines, tuning_summary

    scenario_name, as_json, out = args.scenario, args.json, args.out
    given = (args.budget, args.seed, args.torque_noise)
    if (args.robust or any(v is not None for v in given)) and not args.tune_baselines:
        raise FlexjointError(
            "--budget, --seed, --robust and --torque-noise apply with --tune-baselines only"
        )
    scenario = load_scenario(scenario_name)
    if scenario.is_arm and args.tune_baselines:
        raise FlexjointError(
            f"--tune-baselines searches a single link's baselines; {scenario.name} is an "
            "arm, whose tuner searches EID's per-joint weights (flexjoint tune)"
        )
    names = (comparison_names(scenario) if args.controllers is None
             else parse_controllers(args.controllers, scenario))  # fmt: skip
    tuned = _tuned_baselines(scenario, names, args) if args.tune_baselines else None
    settings = None if tuned is None else {n: t.settings for n, t in tuned.items() if t.result}
    with _arm_sample_bar(scenario.name) as samples:
        runs = compare(scenario, names, settings=settings, samples=samples,
                       progress=lambda what: print(f"running {what}", file=sys.stderr))  # fmt: skip
    tuning = None if tuned is None else tuning_summary(scenario, tuned, _tune_options(args))
    if out is not None:
        data = write_comparison(runs, out, scenario.name, scenario.metrics_after, tuning)
    else:
        data = summary(runs)
        if tuning is not None:
            data["tuning"] = tuning
    if as_json:
        print(json.dumps(data))
    else:
        print(markdown_table(runs, scenario.metrics_after), end="")
        for line in refusals(runs):
            print(printable(line))
        for line in tuning_lines(tuning):
            print(printable(line))
        if out is not None:
            print(f"wrote {out / 'comparison.md'}, .csv, .json, comparison.png and report.html")
    return EXIT_OK


def _tune_options(args: argparse.Namespace) -> Any:
    """``compare --tune-baselines``' options, checked as ``tune`` checks its own."""
    from .analysis.tuning import TuneOptions

    budget = BASELINE_TUNING["budget"] if args.budget is None else args.budget
    seed = BASELINE_TUNING["seed"] if args.seed is None else args.seed
    noise = math.inf if args.torque_noise is None else args.torque_noise
    _check_search(budget, seed, noise)
    return TuneOptions(budget=budget, seed=seed, robust=args.robust, torque_noise=noise)


def _check_search(budget: int, seed: int, torque_noise: float) -> None:
    """Refuse a search's bad ``--budget``, ``--seed`` or ``--torque-noise``."""
    from ._validation import positive_int

    positive_int("--budget", budget)
    if seed < 0:
        raise FlexjointError(f"--seed must be >= 0, got {seed}")
    if not torque_noise > 0.0:
        raise FlexjointError(f"--torque-noise must be > 0 N·m (inf for none), got {torque_noise}")


def _tuned_baselines(scenario: Any, names: tuple[str, ...], args: argparse.Namespace) -> dict:
    """Each baseline of ``names`` tuned (``compare --tune-baselines``), with a bar."""
    from tqdm import tqdm

    from .analysis.baseline_tuning import check_budget, tune_baselines, tuned_names
    from .analysis.tuning import search_evaluations
    from .control.registry import settings_for

    options = _tune_options(args)
    check_budget(scenario, names, options)  # before any run
    searched = [n for n, why in tuned_names(scenario, names).items() if not why]
    total = sum(search_evaluations(settings_for(n, scenario.controller), options.budget)
                for n in searched)  # fmt: skip
    with tqdm(total=total, unit="design", desc=f"tuning baselines of {scenario.name}",
              file=sys.stderr) as bar:  # fmt: skip

        def progress(name: str, evaluation: object) -> None:
            bar.set_postfix(controller=name, refresh=False)
            bar.update()

        return tune_baselines(scenario, names, options, progress)


def _analyze(scenario_name: str, out: Path) -> int:
    from .report.design import write_analysis

    scenario = load_scenario(scenario_name)
    data = write_analysis(scenario, out)
    if scenario.is_arm:
        check = data["coupled_check"]
        assert isinstance(check, dict)
        print(f"{scenario.name}: coupled loop largest real part "
              f"{check['largest_real_part']:+.4g} 1/s along the references, "
              f"{'certified' if data['certified'] else 'NOT certified'}")  # fmt: skip
        joints: list[dict[str, Any]] = data["joints"]  # type: ignore[assignment]
        for i, joint in enumerate(joints):
            _print_margins(f"joint {i + 1}", joint["input_margins"])
        print(f"wrote {out}/poles.png, margins.png, analysis.json, analysis.md, report.html")
        return EXIT_OK
    margins = data["input_margins"]
    assert isinstance(margins, dict)
    if data.get("estimator") == "observer":
        what = "spectral radius" if data["loop_sampled"] else "largest real part (1/s)"
        print(f"{data['scenario']}: linearised loop {what} {data['loop_margin']:.6f}, noise gain "
              f"{data['noise_gain']:.4g} N·m RMS per rad of encoder LSB")  # fmt: skip
        figures = "poles.png, margins.png"
    else:
        slowest = max(p[0] for p in data["closed_loop_poles"])  # type: ignore[attr-defined]
        print(
            f"{data['scenario']}: ||GF||inf {data['gf_hinf']:.4f} at "
            f"{data['gf_peak_frequency']:.3g} rad/s, slowest closed-loop pole {slowest:.3f} rad/s"
        )
        figures = "gf.png, poles.png, disturbance.png, sensitivity.png, margins.png"
    _print_margins("", margins)
    print(f"wrote {out}/{figures}, analysis.json, analysis.md, report.html")
    return EXIT_OK


def _print_margins(where: str, margins: dict[str, Any]) -> None:
    gm = margins["gain_margin"]
    gain = "none" if gm is None else f"{20 * math.log10(gm):.1f} dB"
    lead = f"  {where} " if where else "  "
    print(f"{lead}at the plant input (q = {margins['angle']:.4g} rad): phase margin "
          f"{margins['phase_margin']:.1f} deg at {margins['gain_crossover']:.4g} rad/s, delay "
          f"margin {margins['delay_margin'] * 1e3:.1f} ms, gain margin {gain}")  # fmt: skip


def _tune(
    scenario_name: str, budget: int, seed: int, out: Path, tolerance: float,
    robust: bool = False, torque_noise: float = math.inf,
) -> int:
    from tqdm import tqdm

    from .analysis.tuning import (
        Evaluation,
        TuneOptions,
        check_tunable,
        cost_meaning,
        tune,
        tune_evaluations,
    )
    from .report.tuning import check_runs, write_tuning
    from .scenario_files import read_scenario_text

    _check_search(budget, seed, torque_noise)
    if not 0.0 <= tolerance <= 1.0:
        raise FlexjointError(f"--torque-tolerance must lie in [0, 1], got {tolerance}")
    text, _ = read_scenario_text(scenario_name)
    scenario = load_scenario(scenario_name)
    # a refusal is the only line: before the budget's note
    check_tunable(scenario, robust, torque_noise=torque_noise)
    options = TuneOptions(budget=budget, seed=seed, torque_tolerance=tolerance, robust=robust,
                          torque_noise=torque_noise)
    if scenario.is_arm:
        from .analysis.arm_tuning import ARM_PLANTS

        options = dataclasses.replace(options, plants=ARM_PLANTS)
    evaluations = tune_evaluations(scenario, budget)
    if evaluations != budget:
        print(
            f"flexjoint: --budget {budget} is rounded to {evaluations} evaluations "
            "(whole generations of the differential evolution)",
            file=sys.stderr,
        )
    desc = f"tuning {scenario.name}"
    with tqdm(total=evaluations, unit="design", desc=desc, file=sys.stderr) as bar:
        best = [float("inf")]

        def progress(evaluation: Evaluation) -> None:
            if evaluation.feasible:  # the bar shows what could be returned
                best[0] = min(best[0], evaluation.cost)
            bar.set_postfix(best_feasible=f"{best[0]:.4g}", refresh=False)
            bar.update()

        result = tune(scenario, options, progress)
    what = f"{check_runs(scenario)} {'arms' if scenario.is_arm else 'plants'} from the box"
    print(f"flexjoint: checking both designs on {what}", file=sys.stderr)
    data = write_tuning(scenario, text, result, options, out)
    designs = data["designs"]
    assert isinstance(designs, dict)
    tuned, paper = designs["tuned"], designs["paper"]
    gf = tuned.get("gf_hinf")
    margin = f"||GF||inf {gf:.3f}, " if gf is not None and math.isfinite(gf) else ""
    meaning, unit = cost_meaning(scenario, options)
    print(
        f"{scenario.name}: cost ({meaning}) {result.paper.cost:.4g} {unit} (scenario's "
        f"design) -> {result.best.cost:.4g} {unit} (tuned), {margin}stable on "
        f"{paper['box']['fraction_stable']:.1%} -> {tuned['box']['fraction_stable']:.1%} and "
        f"meeting the specification on {paper['box']['fraction_meeting_spec']:.1%} -> "
        f"{tuned['box']['fraction_meeting_spec']:.1%} of {what}"
    )
    if tuned["box"]["fraction_stable"] < paper["box"]["fraction_stable"]:
        print(
            f"flexjoint: warning: the tuned design is stable on "
            f"{tuned['box']['fraction_stable']:.1%} of the box, the scenario's design on "
            f"{paper['box']['fraction_stable']:.1%}: it is less robust",
            file=sys.stderr,
        )
    print(f"wrote {out}/tuned.toml, report.md, report.html, tune.json, tuning.png")
    return EXIT_OK


def _export(scenario_name: str, sample_time: float | None, out: Path, name: str) -> int:
    from .control.arm_digital import ArmDigitalController
    from .export.c_export import check_out, check_prefix, export_digital_controller

    check_prefix(name)  # before any work: a bad argument is refused at once
    check_out(out)
    if sample_time is not None and not (math.isfinite(sample_time) and 0.0 < sample_time <= 0.1):
        raise FlexjointError(f"--sample-time must lie in (0, 0.1] s, got {sample_time!r}")
    scenario = load_scenario(scenario_name)
    paths, ctrl = export_digital_controller(scenario, out, sample_time, name)
    if isinstance(ctrl, ArmDigitalController) or scenario.is_arm:
        assert isinstance(ctrl, ArmDigitalController) and scenario.is_arm
        method, Ts, own = ctrl.discrete.method.value, ctrl.sample_time, scenario.sample_time
        how = "the first of foh, tustin and zoh whose sampled loop works at this Ts"
    else:
        method, Ts = ctrl.method.value, ctrl.settings.sample_time
        own = None if scenario.digital is None else scenario.digital.sample_time
        how = "the scenario's" if scenario.digital is not None else (
            "the first of zoh, foh and tustin whose sampled loop works at this Ts: the "
            "scenario sets no [controller] discretization"
        )  # fmt: skip
    rate = "" if own is not None or sample_time is not None else (
        "; Ts is the default: the scenario sets no [controller] sample_time (--sample-time)"
    )  # fmt: skip
    print(f"discretization {method} at Ts = {Ts:g} s ({how}){rate}")
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return EXIT_OK


def _percent(fraction: float) -> str:
    """``fraction`` as a percentage with one decimal, or as many more as it takes not to
    read 0 % or 100 % when it is neither (2 unstable runs of 100,000: 99.998 %)."""
    digits = 1
    while digits < 6 and 0.0 < fraction < 1.0 and round(100 * fraction, digits) in (0.0, 100.0):
        digits += 1
    return f"{fraction:.{digits}%}"


def _montecarlo(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .analysis.montecarlo import MAX_CHUNKS, Study, default_chunk, execute
    from .model.uncertainty import SamplingDesign
    from .report.montecarlo import write_report
    from .sim.assembly import scenario_controller
    from .sim.dispatch import batch_needs_compiling, prepare_batch

    scenario = load_scenario(args.scenario)
    # a refusal is the only line, before anything is written
    refusal = scenario.refusal if scenario.is_arm else scenario_controller(scenario)[1]
    if refusal:
        print(f"flexjoint: {'refused: ' if scenario.is_arm else ''}{printable(refusal)}",
              file=sys.stderr)
        return EXIT_FAILED_RUN
    chunk = default_chunk(scenario) if args.chunk_size is None else args.chunk_size
    study = Study(scenario, args.runs, args.seed, SamplingDesign(args.design), chunk)
    if study.n_chunks > MAX_CHUNKS:
        raise FlexjointError(
            f"--runs {args.runs} in chunks of {chunk} makes {study.n_chunks} chunks, "
            f"more than {MAX_CHUNKS}: raise --chunk-size"
        )
    bar = tqdm(total=study.runs, unit="run", desc=scenario.name, file=sys.stderr)
    with bar, _dask_client(args.scheduler, args.dask_local) as client:
        if not scenario.is_arm:
            # compiling (or loading) the kernel is a phase of its own, before the first
            # run; the bar then restarts, so its time and rate are the runs'
            compiling = batch_needs_compiling(scenario)
            phase = ("compiling the batch kernel (once)" if compiling
                     else "loading the batch kernel")  # fmt: skip
            bar.set_description(f"{scenario.name}: {phase}")
            prepare_batch(scenario)
            bar.set_description(scenario.name)
            bar.reset()

        def notice(line: str) -> None:
            bar.write(f"flexjoint: {line}", file=sys.stderr)

        directory = execute(
            study, args.out, resume=args.resume, workers=args.workers, client=client,
            progress=bar.update, notice=notice,
        )  # fmt: skip
    data = write_report(directory)
    stable, met = data["fraction_stable"], data["fraction_meeting_spec"]
    assert isinstance(stable, float) and isinstance(met, float)
    print(
        f"{scenario.name}: {data['runs']} runs, stable {_percent(stable)}, "
        f"meeting the spec {_percent(met)}"
    )
    print(
        f"wrote {args.out}/results.parquet, summary.json, envelope.png, histograms.png, "
        "worst.png, report.md, report.html"
    )
    return EXIT_OK


@contextlib.contextmanager
def _dask_client(address: str | None, local: int | None) -> Iterator[object | None]:
    """A Dask client on ``address``, on a new local cluster of ``local`` workers, or None."""
    if address is None and local is None:
        yield None
        return
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        flag = "--scheduler" if address is not None else "--dask-local"
        raise FlexjointError(
            f"{flag} needs Dask, an optional extra: pip install 'flexjoint[dask]'"
        ) from None

    if address is not None:
        with Client(address) as client:
            yield client
        return
    if local is not None and local < 1:
        raise FlexjointError(f"--dask-local must be >= 1, got {local}")
    with LocalCluster(n_workers=local, threads_per_worker=1) as cluster, Client(cluster) as client:
        yield client


def _reproduce(out: Path) -> int:
    from .report.paper import reproduce

    report = reproduce(out)
    for name, entry in report.items():
        dev = entry["deviation"]
        m = entry["metrics"]
        settling = "" if m["settling_time"] is None else f"settling {m['settling_time']} s, "
        print(
            f"{name}: ||GF||inf {entry['certificate']['gf_hinf']:.4f} "
            f"(paper {entry['printed']['gf_hinf']}), pole deviation "
            f"{max(dev['observer_poles_max_deviation'], dev['feedback_poles_max_deviation']):.1e}, "
            f"{settling}max|e| after 5 s {m['max_error_after']:.4f} rad, "
            f"peak |tau| {m['peak_torque']:.1f} N·m"
        )
    print(f"wrote {out / 'report.md'}, {out / 'report.html'} and the figures under {out}/")
    return EXIT_OK


if __name__ == "__main__":
    raise SystemExit(main())
