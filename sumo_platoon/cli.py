"""The sumo-platoon command line.

Exit status: 0 the run completed, 1 the run failed or was interrupted
(a collision, a SUMO error, a full disk, Ctrl-C or SIGTERM), 2 a user error
in the scenario or the arguments, or a run folder that cannot be written as
asked (one line per problem, no traceback unless ``--debug``).  Verdicts
(docs/verdicts.md) do not change the exit status, except with ``--strict``
(``run``, ``validate``, ``check``): then a verdict "fails" exits 1;
"predicted", "not reached" and "not met" do not.
"""
from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def overrides_from_args(args) -> dict:
    """The scenario overrides of a command line: ``--step-length``, ``--end``, ``--start`` and every ``--set``."""
    out = {}
    if getattr(args, "step_length", None) is not None:
        out["simulation.step_length"] = args.step_length
    if getattr(args, "end", None) is not None:
        out["simulation.end"] = args.end
    if getattr(args, "start", None) is not None:
        out["controller.initial_state"] = args.start
    if getattr(args, "csv", False):
        out["output.csv"] = True
    if getattr(args, "sumocfg", None) is not None:   # relative to where the command runs
        out["network.sumocfg"] = str(Path(args.sumocfg).resolve())
    from .scenario import parse_assignments

    try:
        out.update(parse_assignments(getattr(args, "set", None)))
    except ValueError as exc:
        raise SystemExit(_usage_error(f"--set {exc}")) from None
    return out


def _usage_error(msg: str) -> int:
    print_error(msg, "sumo-platoon: error: ")
    return EXIT_USAGE


def print_error(msg, prefix: str = "error: ") -> None:
    """One error line on stderr, with paths inside the working folder shown relative to it (as typed).

    A character that is not printable (a control character in a value the user gave, say) is shown as its
    Python escape, so that the message stays one line."""
    here = os.getcwd()
    text = str(msg)
    if here != os.sep:
        text = text.replace(here + os.sep, "")
    text = "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)
    print(prefix + text, file=sys.stderr)


def out_folder(value: str, option: str = "--out") -> Path:
    """The folder of an ``--out`` argument; a value SUMO cannot take is a :class:`RunFolderError`."""
    from .io.transaction import RunFolderError

    if not value.strip():
        raise RunFolderError(f"{option} '': must name a folder (for the current folder's run give its name)")
    if "," in value:
        raise RunFolderError(f"{option} {value}: must not contain ',' (SUMO splits its file lists there)")
    return Path(value)


def format_summary(summary) -> str:
    """A short human-readable table of a run's :class:`~sumo_platoon.io.summary.Summary`."""
    from .analysis.safety import display_rows

    last = summary.last_vehicle or {}
    rows = [
        ("status", summary.status),
        ("law", law_text(summary.law)),
        ("vehicles", summary.vehicles),
        ("steps", summary.steps),
        ("simulated time [s]", f"{summary.time_end or 0:.1f}"),
        ("collisions (pairs of vehicles)", f"{summary.collisions} "
                                           f"({_or(summary.platoon_collisions)} with a platoon vehicle)"),
        ("follower headway min [s]", _f(summary.headway_min, 4)),
        ("follower headway max [s]", _f(summary.headway_max, 4)),
        ("max |v - v_d| [m/s]", _f(summary.max_speed_error, 4)),
        ("last vehicle max |v - v_d| [m/s]", _f(last.get("max_speed_error"), 4)),
        ("last vehicle final headway [s]", _f(last.get("headway_final"), 4)),
        ("max |u| [m/s^2]", _f(summary.max_abs_accel, 3)),
        ("min gap [m]", _f(summary.min_gap, 3)),
        *display_rows(summary.safety),
        ("SUMO warnings (sumo.log)", summary.sumo_warnings),
        ("wall time [s]", _f(summary.wall_seconds, 1)),
    ]
    auto = summary.automation
    if auto:
        at = [name for name, _ in rows].index("vehicles")
        rows[at:at + 1] = [("automated vehicles (humans)", f"{auto['vehicles']} ({auto['human_vehicles']})")]
        rows += [("platoons formed (largest)", f"{auto['platoons_formed']} ({auto['largest_platoon']}, cap "
                                               f"{auto['max_size']})"),
                 ("joins / splits / cut-ins", f"{auto['joins']} / {auto['splits']} / {auto['cut_ins']}"),
                 ("largest speed over the limit [m/s]", _f(auto["max_speed_over_limit"], 2)),
                 ("hardest braking [m/s^2]", _f(auto["hardest_braking"], 2))]
    width = max(len(r[0]) for r in rows)
    lines = [f"  {name:<{width}}  {value}" for name, value in rows]
    if summary.safety:
        lines.append(f"  {summary.safety['verdict']}")
    if summary.cause:
        lines.append(f"  cause: {summary.cause}")
    until = summary.metrics_until
    if until:
        lines.append(f"  figures above: up to t = {until['time']:.2f} s ({until['reason']})")
    return "\n".join(lines)


def _or(v, none: str = "-"):
    return none if v is None else v


def law_text(name: str | None) -> str:
    """What drove a run, in words: the paper's law, a user's law or one of SUMO's models."""
    from .scenario.schema import MODELS

    if name is None:
        return "-"   # a summary.json of an older version
    if name == "paper":
        return "paper (the paper's switched feedback)"
    return f"{name} (SUMO's car-following model)" if name in MODELS else f"{name} ([controller] law)"


def _f(v, digits):
    return "-" if v is None else f"{v:.{digits}f}"


def gui_options(args):
    """The sumo-gui options of ``run`` (None: headless); ``--delay``, ``--gui-settings``, ``--gui-keep`` imply ``--gui``."""
    from .sumo.run.gui import GuiOptions

    if not (args.gui or args.delay is not None or args.gui_settings or args.gui_keep):
        return None
    if args.delay is not None and args.delay < 0:
        raise SystemExit(_usage_error(f"--delay {args.delay}: must be >= 0 ms"))
    if args.gui_settings and not Path(args.gui_settings).is_file():
        raise SystemExit(_usage_error(f"--gui-settings {args.gui_settings}: file not found"))
    return GuiOptions(delay_ms=args.delay or 0.0, settings=args.gui_settings, keep=args.gui_keep)


def cmd_run(args) -> int:
    from .scenario import load_scenario
    from .sumo.run.gui import display_problem
    from .sumo.run import run_scenario, run_succeeded

    out = out_folder(args.out)
    gui = gui_options(args)
    if gui is not None and display_problem():
        return _usage_error(display_problem())
    sc = load_scenario(args.scenario, overrides_from_args(args))
    summary = run_scenario(sc, out, progress=not args.no_progress, backend=args.backend, gui=gui or False,
                           force=args.force, isolate=True)
    print(f"run folder: {out}")
    print(format_summary(summary))
    if (out / "validation.csv").exists():
        _print_validation(out)
    if not run_succeeded(summary):
        return EXIT_FAILED
    return _verdict_status(summary.validation, args.strict)


def _verdict_status(entries: dict | None, strict: bool) -> int:
    """The exit status of the steady-state check: 1 only with ``--strict`` and a detector that fails."""
    from .analysis.verdicts import FAILS

    if not entries or "verdict" not in entries:   # no detectors, or a summary from before the verdicts
        return EXIT_OK
    print(verdict_line(entries))
    return EXIT_FAILED if strict and entries["verdict"] == FAILS else EXIT_OK


def verdict_line(entries: dict) -> str:
    """``detectors: holds; 2 of 8 not reached (e1_downstream, e2_downstream)``: the worst verdict, then the others."""
    from .analysis.verdicts import FAILS, NOT_REACHED, PREDICTED

    n = entries.get("detectors", "?")
    parts = [entries["verdict"]]
    for state, key in ((FAILS, "failed"), (PREDICTED, "predicted"), (NOT_REACHED, "not_reached")):
        names = entries.get(key) or []
        if names:
            shown = ", ".join(names[:4]) + (f", ... {len(names) - 4} more" if len(names) > 4 else "")
            parts.append(f"{len(names)} of {n} {state} ({shown})")
    return "detectors: " + "; ".join(parts)


def cmd_compare(args) -> int:
    from .experiments.compare import compare

    out = out_folder(args.out)
    df = compare(Path(args.scenario), out, args.models, overrides_from_args(args),
                 log=(lambda msg: None) if args.no_progress else (lambda msg: print(msg, file=sys.stderr)),
                 force=args.force)
    from .experiments.compare import terminal_table

    print(f"comparison: {out / 'comparison.csv'}, {out / 'comparison.md'} (every column, and what each means)")
    print(terminal_table(df))
    return EXIT_OK if (df["status"] == "completed").all() else EXIT_FAILED


def format_guarantees(g: dict, observed: dict | None = None) -> str:
    """The theorem's hypotheses and bounds with a verdict each, and a run's figures beside them when given."""
    from .analysis.verdicts import format_theorem, theorem_verdicts

    lines = [format_theorem(theorem_verdicts(g, observed))]
    lines += [f"  warning: {w}" for w in g.get("warnings", [])]
    lines += [f"  note: {w}" for w in g.get("notes", [])]
    return "\n".join(lines)


def cmd_check(args) -> int:
    import tempfile

    from .analysis.verdicts import FAILS, theorem_verdicts
    from .scenario import ScenarioError, load_scenario
    from .sumo.prepare.inputs import guarantees, prepare

    summary = _checked(args.run).summary if args.run else None   # the folder first: it is quick to check
    sc = load_scenario(args.scenario, overrides_from_args(args))   # a law that run would refuse: one error line
    with tempfile.TemporaryDirectory(prefix="sumo-platoon-check-") as tmp:
        pp = prepare(sc, Path(tmp)).reference   # the first platoon, or [route] for automated traffic alone
        g = guarantees(sc, pp).as_dict()   # the run's own computation (its summary's "theorem")
    observed, entries = None, None
    if args.run:
        observed = (summary.theorem or {}).get("observed")
        if observed is None:
            why = (f"the run ended ({summary.reason}) before it had any" if summary.status != "completed"
                   else "it had none")
            raise ScenarioError([f"{Path(args.run) / 'summary.json'}: has no 'theorem' with the run's figures: "
                                 f"{why}"])
        entries = summary.validation
    print(f"scenario: {args.scenario}")
    print(format_guarantees(g, observed))
    if args.run and (Path(args.run) / "validation.csv").is_file():
        _print_validation(Path(args.run))
    failed = any(v is not None and v.state == FAILS for *_, v in theorem_verdicts(g, observed))
    return EXIT_FAILED if args.strict and failed else _verdict_status(entries, args.strict)


def _print_validation(run_dir: Path):
    from .analysis.validation import format_table
    from .io.files import read_csv_columns

    table = read_csv_columns(run_dir / "validation.csv")
    if "verdict" not in table:
        print(f"validation.csv predates the verdicts: sumo-platoon validate {run_dir}")
        return
    if "inside" in table:   # automated traffic
        from .analysis.validation import format_traffic_table

        print("detectors: the demand they count, and the flow inside platoons against 1/T (validation.csv):")
        print(format_traffic_table(table))
        return
    print("detectors against the target curve Gamma* at their place, beside the paper's 1/T (validation.csv):")
    print(format_table(table))


def read_run_json(path: Path) -> dict:
    """A JSON file of a run folder as a dict; an unreadable or broken one is a one-line ScenarioError."""
    import json

    from .scenario import ScenarioError

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ScenarioError([f"{path}: not readable as JSON ({exc}): not a run folder of this version"]) from None
    if not isinstance(data, dict):
        raise ScenarioError([f"{path}: not a JSON object: not a run folder of this version"])
    return data


def cmd_validate(args) -> int:
    from .io.summary import write_summary
    from .io.transaction import FolderLock, target_path
    from .scenario import ScenarioError
    from .sumo.readouts.detectors import LAYOUT_FILE, validate_run

    run_dir = Path(args.run_dir)
    older = "not a run folder of this version"
    checked = _checked(run_dir, needs={"scenario.json": older, "profile.csv": older,
                                       LAYOUT_FILE: "the run had no detectors: run it with [detectors] enabled = "
                                                    "true"},
                       writes="detectors.csv, passages.csv, validation.csv and summary.json")
    if (run_dir / "limit_changes.csv").is_file() and not (run_dir / "profile_changes.csv").is_file():
        raise ScenarioError([f"{run_dir}: the speed limits changed during this run but it has no "
                             "profile_changes.csv (written since the check follows v_d in time): re-run "
                             "the scenario to check it"])
    lock = FolderLock(target_path(run_dir))   # no run may replace the folder while its files are rewritten
    lock.acquire()
    try:
        summary = checked.summary
        for name in ("scenario.json", LAYOUT_FILE):
            read_run_json(run_dir / name)
        try:
            _, entries = validate_run(run_dir, summary)
        except (KeyError, TypeError, AttributeError) as exc:
            raise ScenarioError([f"{run_dir}: scenario.json or {LAYOUT_FILE} does not have this version's "
                                 f"layout ({type(exc).__name__}: {exc}): not a run folder of this version"]) from None
        summary.validation = entries
        write_summary(run_dir / "summary.json", summary)
    finally:
        lock.release()
    _print_validation(run_dir)
    return _verdict_status(entries, args.strict)


def _checked(folder, accept=("run",), needs=None, writes: str = ""):
    """The folder through the one reader (:func:`~sumo_platoon.io.run_folder.check_folder`); its notes on stderr."""
    from .io.run_folder import check_folder

    checked = check_folder(folder, accept, needs, writes)
    for line in checked.notes:
        print(f"note: {line}", file=sys.stderr)
    return checked


def _on_folder(folder, action, writes: str) -> int:
    """``action(checked)`` on a run or compare folder; one line and exit 2 for a folder that is not one."""
    import json

    from .io.run_folder import MissingRunFile

    checked = _checked(folder, ("run", "compare"), writes=writes)
    try:
        for path in action(checked):
            print(path)
    except MissingRunFile as exc:
        print_error(exc)
        return EXIT_USAGE
    except json.JSONDecodeError as exc:
        print_error(f"{folder}: a JSON file of the folder is not readable ({exc})")
        return EXIT_USAGE
    return EXIT_OK


def cmd_report(args) -> int:
    from .report.page import REPORT_FILE, write_report

    return _on_folder(args.folder, lambda c: [write_report(c.path)], writes=REPORT_FILE)


def cmd_plot(args) -> int:
    from .report.plot import figures_available, write_figures

    if not figures_available():
        return _usage_error("the figures need matplotlib: pip install -e '.[figures]'")
    return _on_folder(args.folder, lambda c: write_figures(c.path, *_plot_options(args, c), args.bumper),
                      writes="" if args.out else "its figures (PNG files)")


def _plot_options(args, checked) -> tuple:
    """``--out`` (made, if it can be) and ``--vehicles`` (vehicles the run has) of ``plot``, checked."""
    from .io.transaction import RunFolderError, writable_folder

    if checked.kind != "run" and (args.out or args.vehicles):
        raise RunFolderError(f"{checked.path}: is a compare folder: --out and --vehicles apply to a run folder "
                             "(a compare folder's figures go into each model's folder)")
    if args.vehicles:
        summary = checked.summary
        most = max([int(p.get("vehicles") or 0) for p in (summary.platoons or {}).values()]
                   or [int(summary.vehicles or 0)])
        wrong = [v for v in args.vehicles if not 1 <= v <= most]
        if wrong:
            raise RunFolderError(f"--vehicles {','.join(map(str, wrong))}: {checked.path} has vehicles 1 to {most}")
    return (writable_folder(args.out, "--out") if args.out else None), args.vehicles


def cmd_export(args) -> int:
    from .io.trajectories import export_csv

    run_dir = Path(args.run_dir)
    _checked(run_dir, needs={"trajectories.parquet": "the run wrote its trajectories as CSV only, or none "
                                                     "([output] parquet = false, or vehicles = [])"},
             writes="trajectories.csv")
    print(f"wrote {export_csv(run_dir)}")
    return EXIT_OK


def cmd_sweep(args) -> int:
    from .experiments.sweep import finished, run_sweep

    if args.workers is not None and args.workers < 1:
        return _usage_error(f"--workers {args.workers}: must be >= 1")
    frame = run_sweep(args.sweep, out_folder(args.out), workers=args.workers, scheduler=args.scheduler,
                      progress=not args.no_progress)
    failed = frame[[not finished(r) for r in frame.to_dict("records")]]
    print(f"sweep folder: {args.out}  ({len(frame)} cases, {len(failed)} failed; table: sweep.parquet, sweep.csv)")
    for _, row in failed.iterrows():
        print(f"  failed {row['case']}: {row['error']}")
    return EXIT_OK if failed.empty else EXIT_FAILED


def _executor_options(args) -> dict:
    """The keyword arguments of ``--workers``, ``--scheduler`` and ``--no-progress`` (a bad count: exit 2)."""
    if args.workers is not None and args.workers < 1:
        raise SystemExit(_usage_error(f"--workers {args.workers}: must be >= 1"))
    return {"workers": args.workers, "scheduler": args.scheduler, "progress": not args.no_progress,
            "warn": lambda line: print(f"warning: {line}", file=sys.stderr)}


def cmd_capacity(args) -> int:
    from .experiments.capacity import run_study
    from .experiments.sweep import finished

    options = _executor_options(args)
    out = out_folder(args.out)
    tables = run_study(args.study, out, **options)
    page = _capacity_page(out)
    failed = [r for r in tables.records.values() if not finished(r)]
    print(f"capacity study: {out}  ({len(tables.records)} cases, {len(failed)} failed; tables: capacity.csv, "
          f"cases.csv{'; page: ' + str(page) if page else ''})")
    for r in failed:
        print(f"  failed {r['case']}: {r.get('error', '')}")
    return EXIT_OK if not failed else EXIT_FAILED


def _capacity_page(out: Path):
    """capacity.html and capacity.png of a study folder (None without matplotlib)."""
    from .report.capacity import write_capacity_page
    from .report.plot import figures_available

    return write_capacity_page(out) if figures_available() else None


def _add_executor_arguments(parser) -> None:
    """``--workers``, ``--scheduler`` and ``--no-progress`` of the commands that run many cases."""
    parser.add_argument("--workers", type=int, help="cases run at once on this machine (default: its cores)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://10.0.0.5:8786")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def add_capacity_parser(sub) -> None:
    cap = add_command(sub, "capacity", help="a work zone's capacity at every share of automated vehicles",
                         description="Run a capacity study (STUDY.toml): every controller at every share and seed "
                                     "on a lane-drop road, SUMO's own detectors measuring the breakdown flow, the "
                                     "queue discharge, travel time and delay, the queue, TTC conflicts, fuel and "
                                     "CO2. Writes DIR/capacity.csv (mean and interval over the seeds), "
                                     "DIR/cases.csv, DIR/capacity.html and DIR/capacity.png; each case's SUMO "
                                     "inputs stay in DIR/cases/<case>/ for sumo -c case.sumocfg.")
    cap.add_argument("study", metavar="STUDY", help="study TOML file")
    cap.add_argument("--out", required=True, help="study folder (a new one, or one to go on with)")
    _add_executor_arguments(cap)
    cap.set_defaults(func=cmd_capacity)


def cmd_battery(args) -> int:
    from .experiments.battery import FAIL, MARKDOWN_FILE, PAGE_FILE, run_battery
    from .report.plot import figures_available

    options = _executor_options(args)
    options.pop("warn")
    out = out_folder(args.out)
    table = run_battery(args.target, out, cases=args.cases, **options)
    if figures_available():
        from .report.battery import write_battery_page

        write_battery_page(out)
    print((out / MARKDOWN_FILE).read_text(encoding="utf-8"), end="")
    page = out / PAGE_FILE
    print(f"battery folder: {out}  (battery.csv, battery.md{', ' + PAGE_FILE if page.is_file() else ''})")
    return EXIT_FAILED if (table["verdict"] == FAIL).any() else EXIT_OK


def add_battery_parser(sub) -> None:
    bat = add_command(sub, "battery", help="the standard tests (braking, sinusoid, stop-and-go, cut-ins, cut-out) "
                                           "on every controller, each judged by its source's criterion",
                      description="Run the standard test battery (docs/battery.md): Plexe's braking and sinusoidal "
                                  "leaders, Euro NCAP CCRb, stop-and-go, an emergency stop, UN R157's cut-ins and a "
                                  "cut-out, on the paper's law, spacing_first, linear_acc, the delay-compensated law "
                                  "and SUMO's ACC, CACC and Krauss, or on one law or scenario's controller. Writes "
                                  "DIR/battery.csv, DIR/battery.md, DIR/battery.html with a figure per case, and "
                                  "every case's scenario in DIR/scenarios/. Exit 1 when a test fails.")
    bat.add_argument("target", nargs="?", metavar="LAW or SCENARIO",
                     help='a law "package.module:function", or a scenario whose [controller], [actuator], '
                          "[sensor], [v2v] and time headway are the controller (default: every standard one)")
    bat.add_argument("--out", required=True, help="battery folder (new or empty)")
    bat.add_argument("--cases", nargs="+", metavar="CASE", help="only these cases or tests (default: all)")
    _add_executor_arguments(bat)
    bat.set_defaults(func=cmd_battery)


def cmd_falsify(args) -> int:
    from .experiments.falsify import SHRUNK_FILE, TRIALS_FILE, WORST_FILE, run_falsify
    from .scenario import parse_assignments

    if args.budget < 1:
        return _usage_error(f"--budget {args.budget}: must be at least 1 (simulations per search)")
    options = _executor_options(args)
    options.pop("warn")
    out = out_folder(args.out)
    try:
        fixed = parse_assignments(args.set)
    except ValueError as exc:
        return _usage_error(f"--set {exc}")
    state = run_falsify(args.study, out, args.budget, samplers=args.sampler, seed=args.seed,
                        stop_at_failure=args.stop_at_failure or None, fixed=fixed, **options)
    _falsify_figures(out, state)
    for r in state["searches"]:
        found = (f"first failure at simulation {r['simulations_to_failure']}" if r["simulations_to_failure"]
                 else "no failure")
        print(f"  {r['search']:>7}: {r['complete']} trials, lowest robustness {r['best']}, {found}")
    worst = state.get("worst")
    if worst:
        print(f"worst case: {out / WORST_FILE} ({worst['search']} trial {worst['trial']}, robustness "
              f"{worst['value']!r}{', fails' if worst['failed'] else ''})")
    if state.get("shrunk"):
        print(f"shrunk: {out / SHRUNK_FILE} (size {state['shrunk']['size']:.3g} of the worst's "
              f"{state['shrunk']['size_worst']:.3g})")
    cost = state["cost"]
    rate = cost.get("simulations_per_minute")
    print(f"falsification folder: {out}  ({TRIALS_FILE}; {cost['simulations']} simulations"
          f"{f', {rate:.1f} per minute' if rate else ''})")
    return EXIT_FAILED if worst and worst["failed"] else EXIT_OK


def _falsify_figures(out: Path, state: dict) -> None:
    """falsify.png and worst_time_space.png of a falsification folder (nothing without matplotlib)."""
    from .report.plot import figures_available

    if not figures_available():
        return
    import pandas as pd

    from .experiments.falsify import TRIALS_FILE
    from .report.falsify import write_figures

    worst = state.get("worst")
    write_figures(out, pd.read_csv(out / TRIALS_FILE), state["objectives"][0], state.get("fail_below", 0.0),
                  Path(worst["run_dir"]) if worst else None)


def add_falsify_parser(sub) -> None:
    fal = add_command(sub, "falsify", help="search for the worst case of a scenario: the lowest safety margin",
                      description="Search the space of a falsification study (STUDY.toml, docs/falsify.md) for the "
                                  "case with the lowest signed robustness (the smallest gap, TTC or RSS margin, "
                                  "negative on a collision, or 1 - the string ratio): optuna's TPE or CMA-ES beside "
                                  "random search, each trial a run in a child process. Writes DIR/trials.csv, "
                                  "DIR/worst.toml (sumo-platoon run reproduces it), DIR/shrunk.toml (the smallest "
                                  "perturbation that still fails), DIR/falsify.png and DIR/worst_time_space.png; "
                                  "DIR/search.db lets the same command go on where it stopped. Exit 1 when a "
                                  "failure was found.")
    fal.add_argument("study", metavar="STUDY", help="falsification study TOML file")
    fal.add_argument("--budget", type=int, required=True, metavar="N", help="simulations of each search (>= 1)")
    fal.add_argument("--out", required=True, help="falsification folder (new, empty, or one to go on with)")
    fal.add_argument("--sampler", nargs="+", choices=("tpe", "cmaes", "random"),
                     help="only these searches (default: the study's samplers)")
    fal.add_argument("--seed", type=int, help="the searches' seed (default: the study's [falsify] seed)")
    fal.add_argument("--stop-at-failure", action="store_true", help="end each search at its first failure")
    fal.add_argument("--set", action="append", metavar="KEY=VALUE",
                     help="add a dotted scenario key to the study's [set] (repeatable), e.g. sensor.delay=0.0")
    _add_executor_arguments(fal)
    fal.set_defaults(func=cmd_falsify)


def cmd_calibrate(args) -> int:
    from .experiments.calibrate import CALIBRATION_CSV, best_point, human_table, run_calibration

    options = _executor_options(args)
    out = out_folder(args.out)
    frame = run_calibration(args.study, out, **options)
    shown = frame.drop(columns=[c for c in ("discharge_vphpl_low", "discharge_vphpl_high") if c in frame])
    print(f"calibration: {out / CALIBRATION_CSV}")
    print(shown.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    best = best_point(frame)
    if best is None:
        print("no point of [calibrate.grid] puts the queue discharge in [calibrate] band: widen the grid")
        return EXIT_FAILED
    names = [c for c in frame.columns if c not in CALIBRATION_COLUMNS]
    print(f"nearest the target in the band: point {int(best['point'])}, "
          f"{best['discharge_vphpl']:.0f} veh/h/lane; for the study file:")
    print(human_table(best, names))
    return EXIT_OK


#: The columns of calibration.csv that are not vType attributes.
CALIBRATION_COLUMNS = ("point", "vtype", "seeds", "discharge_vphpl", "discharge_vphpl_low", "discharge_vphpl_high",
                       "breakdown_vphpl", "in_band", "interval_in_band", "distance_vphpl")


def add_calibrate_parser(sub) -> None:
    cal = add_command(sub, "calibrate", help="search the human drivers' vType for a queue discharge in the field range",
                         description="Run a capacity study's road with human drivers only, for SUMO's defaults and "
                                     "for every combination of [calibrate.grid] (vType attributes on top of "
                                     "[human]), and write DIR/calibration.csv: the queue discharge of each point "
                                     "with its interval over [calibrate] seeds, and whether it lies in [calibrate] "
                                     "band. Prints the point nearest [calibrate] target as a [human] table.")
    cal.add_argument("study", metavar="STUDY", help="study TOML file with a [calibrate.grid] table")
    cal.add_argument("--out", required=True, help="calibration folder (a new one, or one to go on with)")
    _add_executor_arguments(cal)
    cal.set_defaults(func=cmd_calibrate)


def read_run(run_dir: Path) -> dict:
    """The tables of a run folder that ``diff`` compares (only those it has), read through :mod:`.io`."""
    from .analysis.run_diff import KEYS
    from .io.run_folder import SUMMARY, has, read_json, read_table
    from .io.trajectories import read_trajectories, trajectory_files

    tables = {"summary": read_json(run_dir, SUMMARY)}
    if trajectory_files(run_dir):
        tables["trajectories"] = read_trajectories(run_dir)
    for name in KEYS:
        if name.endswith(".csv") and has(run_dir, name):
            tables[name] = read_table(run_dir, name)
    return tables


def run_folders_below(root: Path) -> list[Path]:
    """The run folders (those with a summary.json) below ``root``, as paths relative to it."""
    return sorted(p.parent.relative_to(root) for p in root.rglob("summary.json"))


def diff_pairs(a: Path, b: Path, tree: bool) -> list[tuple[Path, Path]]:
    """The pairs of run folders ``diff`` compares: A and B, or with ``tree`` (or two folders that are not run
    folders themselves, such as compare or sweep folders) every run folder below either, paired by name."""
    from .scenario import ScenarioError

    for root in (a, b):
        if not root.is_dir():
            raise ScenarioError([f"{root}: is a file, not a run folder" if root.exists() else f"{root}: no such folder"])
    runs = [(root / "summary.json").is_file() for root in (a, b)]
    if not tree and all(runs):
        return [(a, b)]
    if not tree and any(runs):
        other = b if runs[0] else a
        raise ScenarioError([f"{other}: not a run folder (no summary.json), while {a if runs[0] else b} is one"])
    below = {}
    for root in (a, b):
        below[root] = run_folders_below(root)
        if not below[root]:
            raise ScenarioError([f"{root}: not a run folder (no summary.json) and no run folder below it"])
    names = sorted(set(below[a]) | set(below[b]))
    return [(a / n, b / n) for n in names]


def cmd_diff(args) -> int:
    import json

    from .analysis.run_diff import TableDifference, format_run_difference, run_difference
    from .io.run_folder import MissingRunFile
    from .scenario import ScenarioError

    if not args.tol >= 0:
        return _usage_error(f"--tol {args.tol}: must be >= 0")
    a, b = Path(args.run_a), Path(args.run_b)
    pairs = diff_pairs(a, b, args.tree)
    agree = 0
    for pa, pb in pairs:
        for p in (pa, pb):   # each run folder through the one reader: not one a run writes, nor an older version's
            if (p / "summary.json").is_file():
                _checked(p)
        print(f"{pa} <> {pb}")
        only = "A" if not (pb / "summary.json").is_file() else "B" if not (pa / "summary.json").is_file() else ""
        try:
            diffs = [TableDifference("run folder", (0, 0), problems=(f"only in {only}",))] if only \
                else run_difference(read_run(pa), read_run(pb))
        except (MissingRunFile, json.JSONDecodeError) as exc:
            raise ScenarioError([f"{pa} or {pb}: not readable as a run folder ({exc})"]) from None
        print(format_run_difference(diffs, args.tol))
        agree += not any(d.beyond(args.tol) for d in diffs)
    if len(pairs) > 1:
        print(f"{agree} of {len(pairs)} run folders agree to {args.tol:g}")
    return EXIT_OK if agree == len(pairs) else EXIT_FAILED


def version_text() -> str:
    """What ``--version`` prints: this package's version, SUMO's (the eclipse-sumo wheel) and Python's."""
    from importlib.metadata import PackageNotFoundError, version

    from . import __version__

    try:
        sumo = version("eclipse-sumo")
    except PackageNotFoundError:
        sumo = "not installed"
    return f"sumo-platoon {__version__} (SUMO {sumo}, Python {sys.version.split()[0]})"


def cmd_init(args) -> int:
    from .scenario import ScenarioError
    from .scenario.starter import Section, StarterError, StarterRoad, parse_section, starter_files

    if args.lane_drop:
        return _init_lane_drop(args)
    try:
        sections = tuple(parse_section(s) for s in args.limits) if args.limits else \
            (Section(20.0), Section(10.0), Section(20.0))
        road = StarterRoad(sections, args.vehicles, args.headway, args.lanes, args.lane, args.vehicle_length,
                           args.ramp_length, args.step_length)
        files = starter_files(road, _init_command(args))
    except StarterError as exc:
        raise ScenarioError([f"init: {exc}"]) from None
    out = _write_init_files(Path(args.dir), files, args.force)
    print(f"next: sumo-platoon run {out / 'scenario.toml'} --out {out / 'run'}")
    return EXIT_OK


def _init_lane_drop(args) -> int:
    """``init DIR --lane-drop B:I[:A]``: a lane-drop road and a capacity study of it."""
    from .scenario import ScenarioError
    from .scenario.lane_drop import LaneDropError, LaneDropRoad, lane_drop_files, parse_lane_drop
    from .scenario.starter import StarterError, parse_section

    try:
        before, inside, after = parse_lane_drop(args.lane_drop)
        sections = [parse_section(s) for s in args.limits] if args.limits else []
        if sections and len(sections) != 3:
            raise LaneDropError("with --lane-drop, --limits gives three sections: before, in and after the zone "
                                "(SPEED[:LENGTH] each, e.g. 33.33:4000 22.22:1000 33.33:1000)")
        road = LaneDropRoad(before, inside, after)
        if sections:
            lengths = {f"{part}_length": sec.length for part, sec in zip(("approach", "zone", "exit"), sections)
                       if sec.length is not None}
            road = LaneDropRoad(before, inside, after, sections[0].speed, sections[1].speed, sections[2].speed,
                                **lengths)
        if args.taper is not None:
            road = LaneDropRoad(**{**road.__dict__, "taper_length": args.taper})
        files = lane_drop_files(road, _init_command(args))
    except (LaneDropError, StarterError) as exc:
        raise ScenarioError([f"init: {exc}"]) from None
    _write_init_files(Path(args.dir), files, args.force)
    print(f"next: sumo-platoon capacity {Path(args.dir) / 'study.toml'} --out {Path(args.dir) / 'capacity'}")
    return EXIT_OK


def _write_init_files(out: Path, files: dict, force: bool) -> Path:
    """Write ``files`` into ``out`` (see :func:`_init_folder`), all or none; returns the folder."""
    from .io.files import signals_deferred, write_text
    from .scenario import ScenarioError

    out = _init_folder(out)
    clash = [n for n in files if (out / n).exists()]
    if clash and not force:
        raise ScenarioError([f"{out}: {', '.join(clash)} already there; --force overwrites"])
    with signals_deferred():   # the three files, or none: a signal waits until they are written
        for name, text in files.items():
            write_text(out / name, text)
    print(f"wrote {', '.join(str(out / n) for n in files)}")
    return out


def _init_folder(out: Path) -> Path:
    """The folder ``init`` writes into, made if needed: not a file, not a folder another command wrote."""
    from .io.run_folder import KIND_NAMES, kind_of
    from .io.transaction import RunFolderError, writable_folder

    kind = kind_of(out) if out.is_dir() else None
    if kind not in (None, "init"):
        raise RunFolderError(f"{out}: holds a {KIND_NAMES[kind]}; init writes a scenario into a new folder, an "
                             "empty one or one init wrote")
    return writable_folder(out, "init")


def _init_command(args) -> str:
    """The init command line that writes these files again (for the scenario's header)."""
    words = ["sumo-platoon init", args.dir]
    if args.lane_drop:
        words += ["--lane-drop", args.lane_drop] + (["--limits", *args.limits] if args.limits else []) \
            + ([f"--taper {args.taper:g}"] if args.taper is not None else [])
        return " ".join(words)
    if args.limits:
        words += ["--limits", *args.limits]
    words += [f"--lanes {args.lanes}", f"--lane {args.lane}", f"--vehicles {args.vehicles}",
              f"--headway {args.headway:g}"]
    for opt in ("vehicle_length", "ramp_length", "step_length"):
        if getattr(args, opt) is not None:
            words.append(f"--{opt.replace('_', '-')} {getattr(args, opt):g}")
    return " ".join(words)


def add_init_parser(sub) -> None:
    ini = add_command(
        sub, "init", help="write a road (nodes, edges) and a scenario that runs as written",
        description="Write DIR/road.nod.xml, DIR/road.edg.xml and DIR/scenario.toml: a straight road of "
                    "sections with their own speed limits, and a platoon that starts on the target curve of "
                    "the first section. leader_position, the first section's length, the ramp length and the "
                    "end time are computed; the scenario's comments say how.")
    ini.add_argument("dir", metavar="DIR", help="folder to write the three files into (created if needed)")
    ini.add_argument("--limits", nargs="+", metavar="SPEED[:LENGTH]",
                     help="the sections in driving order: speed limit [m/s] and length [m]; a length left out "
                          "is computed (default: 20 10 20, a work zone at half speed)")
    ini.add_argument("--lanes", type=int, default=1, metavar="N", help="lanes of every section (default 1)")
    ini.add_argument("--lane", type=int, default=0, metavar="INDEX", help="the platoon's lane, 0 the rightmost (default 0)")
    ini.add_argument("--vehicles", type=int, default=10, metavar="N", help="vehicles in the platoon (default 10)")
    ini.add_argument("--headway", type=float, default=1.0, metavar="T", help="time headway T [s] (default 1)")
    ini.add_argument("--vehicle-length", type=float, metavar="M", help="[m] (default: the scenario default)")
    ini.add_argument("--ramp-length", type=float, metavar="M",
                     help="[m] of each limit change (default: the scenario default, longer if needed for "
                          "T*M <= 0.02, the paper's)")
    ini.add_argument("--step-length", type=float, metavar="S", help="SUMO step [s] (default: the scenario default)")
    ini.add_argument("--lane-drop", metavar="BEFORE:IN[:AFTER]",
                     help="write a lane-drop work zone instead (road.nod.xml, road.edg.xml) and a capacity study "
                          "of it (study.toml): lanes before, in and after the zone, e.g. 2:1 or 3:2; --limits "
                          "then gives the three sections (default 33.33:4000 22.22:1000 33.33:1000)")
    ini.add_argument("--taper", type=float, metavar="M",
                     help="with --lane-drop: length of the taper where the closed lanes end [m] (default 250; "
                          "0: they end where the zone begins)")
    ini.add_argument("--force", action="store_true", help="overwrite the files if they are there")
    ini.set_defaults(func=cmd_init)


STRICT_HELP = "exit 1 when a detector's verdict is 'fails' (not for 'predicted' or 'not reached')"
SET_HELP = ("override a scenario key by its dotted name; VALUE is TOML (a bare word is a string), "
            "e.g. platoon.vehicles=10 or 'platoon.perturbations=[{vehicle = 3, dx = 5.0}]' (repeatable)")
#: The reference page of the commands, in the repository (``mkdocs serve`` shows the site).
REFERENCE = "docs/reference/cli.md"
#: One example per command, shown at the end of its ``--help`` and on the reference page.
EXAMPLES = {
    "init": "sumo-platoon init myroad --limits 25:1600 15:1000 25:1400 --vehicles 12",
    "run": "sumo-platoon run scenarios/workzone.toml --out runs/workzone",
    "sweep": "sumo-platoon sweep headways.toml --out runs/headways --workers 2",
    "check": "sumo-platoon check scenarios/workzone.toml --run runs/workzone",
    "validate": "sumo-platoon validate runs/workzone --strict",
    "export": "sumo-platoon export runs/workzone --csv",
    "report": "sumo-platoon report runs/workzone",
    "plot": "sumo-platoon plot runs/workzone --vehicles 10,50,100",
    "compare": "sumo-platoon compare scenarios/workzone.toml --out runs/compare --models paper krauss cacc",
    "diff": "sumo-platoon diff runs/before runs/after --tol 1e-9",
    "capacity": "sumo-platoon capacity scenarios/capacity/drop_2to1.toml --out runs/capacity_2to1 --workers 2",
    "battery": "sumo-platoon battery --out runs/battery --workers 2",
    "falsify": "sumo-platoon falsify studies/falsify/paper_delay.toml --budget 100 --out runs/falsify --workers 2",
    "calibrate": "sumo-platoon calibrate scenarios/capacity/drop_2to1.toml --out runs/calibrate_2to1",
}


class _HelpFormatter(argparse.HelpFormatter):
    """argparse's formatter, except that a text with line breaks (an epilog) keeps them."""

    def _fill_text(self, text, width, indent):
        if "\n" in text:
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def command_epilog(name: str) -> str:
    """The end of a command's ``--help``: its example and its reference page."""
    return f"example:\n  {EXAMPLES[name]}\n\nreference: {REFERENCE}#sumo-platoon-{name}"


def add_command(sub, name: str, help: str, description: str | None = None) -> argparse.ArgumentParser:
    """A subcommand's parser, with its example and reference link at the end of its ``--help``."""
    return sub.add_parser(name, help=help, description=description or help[0].upper() + help[1:] + ".",
                          epilog=command_epilog(name), formatter_class=_HelpFormatter)


def _indices(text: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: comma-separated vehicle indices, e.g. 10,20,30") from None


def _add_export(sub) -> None:
    exp = add_command(sub, "export", help="write a run folder's trajectories in another format",
                      description="Write trajectories.csv from a run folder's trajectories.parquet "
                                  "(the same text [output] csv = true writes during the run).")
    exp.add_argument("run_dir", metavar="DIR", help="run folder written by 'sumo-platoon run'")
    exp.add_argument("--csv", action="store_true", required=True, help="write trajectories.csv")
    exp.set_defaults(func=cmd_export)


def _add_sweep(sub) -> None:
    sw = add_command(sub, "sweep", help="run the cases of a sweep file, locally or on a Dask cluster")
    sw.add_argument("sweep", help="sweep TOML file (base scenario + [grid] / [[cases]] of dotted keys)")
    sw.add_argument("--out", required=True, help="sweep folder: cases/<case>/ run folders and sweep.parquet")
    sw.add_argument("--workers", type=int, help="cases run at once on this machine (default: its cores)")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://10.0.0.5:8786")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    sw.set_defaults(func=cmd_sweep)


def _add_diff(sub) -> None:
    dif = add_command(sub, "diff", help="compare two run folders: the largest differences per column and vehicle",
                      description="Compare two run folders: trajectories, vehicles.csv, validation.csv, "
                                     "passages.csv, detectors.csv and the summary's figures (timings, paths and "
                                     "versions left out). Prints the largest differences per column and per "
                                     "vehicle. Exit status 0 when they agree to --tol, 1 when they differ beyond "
                                     "it, 2 when a folder is missing or not a run folder. Two folders that are "
                                     "not run folders themselves (compare, sweep folders) are compared run "
                                     "folder by run folder, as with --tree.")
    dif.add_argument("run_a", metavar="RUN_A", help="a run folder (with --tree: a folder of run folders)")
    dif.add_argument("run_b", metavar="RUN_B", help="the run folder to compare with it")
    dif.add_argument("--tol", type=float, default=0.0, metavar="X",
                     help="largest |difference| that still counts as the same (default 0: identical)")
    dif.add_argument("--tree", action="store_true",
                     help="compare every run folder below RUN_A and RUN_B, paired by their path below them")
    dif.set_defaults(func=cmd_diff)


def add_sumo_arguments(run: argparse.ArgumentParser) -> None:
    """``run``'s sumo-gui options and its ``--sumocfg``."""
    run.add_argument("--gui", action="store_true",
                     help="show the run in sumo-gui (through traci), members coloured by the law's branch")
    run.add_argument("--delay", type=float, metavar="MS", help="sumo-gui's delay between steps [ms] (implies --gui)")
    run.add_argument("--gui-settings", metavar="FILE", help="a sumo-gui settings file (implies --gui)")
    run.add_argument("--gui-keep", action="store_true",
                     help="leave the sumo-gui window open at the end; the command returns when it is closed "
                          "(implies --gui)")
    run.add_argument("--sumocfg", metavar="FILE",
                     help="a SUMO configuration: override [network] sumocfg (its net, traffic, times, options)")


def _add_checks(sub) -> None:
    """``check`` and ``validate``: the theorem's table and the detectors' verdicts."""
    check = add_command(sub, "check", help="the theorem's hypotheses and bounds for a scenario (and a run's figures)",
                        description="Print the theorem's hypotheses and bounds for a scenario's initial state, "
                                    "each with a verdict; with --run, a run's figures beside them.")
    check.add_argument("scenario", help="scenario TOML file")
    check.add_argument("--run", help="a run folder of this scenario: show its observed figures beside the bounds")
    check.add_argument("--step-length", type=float, help="override [simulation] step_length [s]")
    check.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP)
    check.add_argument("--strict", action="store_true",
                       help="exit 1 when a row of the theorem table or (with --run) a detector fails")
    check.set_defaults(func=cmd_check)

    val = add_command(sub, "validate", help="judge a run folder's detector readings against the target curve",
                      description="Re-parse the detector outputs of a run folder, write detectors.csv, "
                                  "passages.csv and validation.csv (with a verdict per detector), update "
                                  "summary.json and print the table. Exit status 0, as for 'run'; with "
                                  "--strict 1 when a detector fails.")
    val.add_argument("run_dir", metavar="DIR", help="run folder written by 'sumo-platoon run'")
    val.add_argument("--strict", action="store_true", help=STRICT_HELP)
    val.set_defaults(func=cmd_validate)


class _VersionAction(argparse.Action):
    """``--version``: :func:`version_text`, looked up only when asked (the package metadata takes 30 ms to read)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0,
                         help=help or "show program's version number and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_text())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sumo-platoon", formatter_class=_HelpFormatter,
        description="Drive platoons through SUMO with the paper's switched feedback, and check the paper's "
                    "promises against what SUMO measures.",
        epilog="example (the paper's work zone, then its report page):\n"
               f"  {EXAMPLES['run']}\n  {EXAMPLES['report']}\n\n"
               "sumo-platoon COMMAND --help shows a command's options and an example.\n"
               f"docs: docs/getting-started.md; every command: {REFERENCE}")
    parser.add_argument("--version", action=_VersionAction)
    parser.add_argument("--debug", action="store_true", help="show tracebacks for errors")
    sub = parser.add_subparsers(dest="command", required=True)
    add_init_parser(sub)

    run = add_command(sub, "run", help="run a scenario headless and write its run folder")
    run.add_argument("scenario", help="scenario TOML file")
    run.add_argument("--out", required=True, help="run folder to write (a new folder)")
    run.add_argument("--force", action="store_true", help="replace an existing run folder --out whole")
    run.add_argument("--step-length", type=float, help="override [simulation] step_length [s]")
    run.add_argument("--end", type=float, help="override [simulation] end [s]")
    run.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP)
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--csv", action="store_true",
                     help="also write trajectories.csv (as [output] csv = true; Parquet is the default format)")
    run.add_argument("--backend", choices=("libsumo", "traci"), default="libsumo",
                     help="how to talk to SUMO (default libsumo; traci is a socket, slower)")
    add_sumo_arguments(run)
    run.add_argument("--strict", action="store_true", help=STRICT_HELP)
    run.set_defaults(func=cmd_run)

    _add_sweep(sub)
    add_capacity_parser(sub)
    add_battery_parser(sub)
    add_falsify_parser(sub)
    add_calibrate_parser(sub)
    _add_checks(sub)
    _add_export(sub)
    _add_diff(sub)
    rep = add_command(sub, "report", help="write report.html: one self-contained page of a run or compare folder")
    rep.add_argument("folder", metavar="DIR", help="a run folder (sumo-platoon run) or a compare folder (compare)")
    rep.set_defaults(func=cmd_report)

    plot = add_command(sub, "plot", help="write a run folder's figures as PNG (a compare folder: every model's)")
    plot.add_argument("folder", metavar="DIR", help="a run folder (sumo-platoon run) or a compare folder (compare)")
    plot.add_argument("--out", help="write the figures here instead of into the run folder")
    plot.add_argument("--vehicles", type=_indices, help="comma-separated vehicle indices (default 10, 20, ...)")
    plot.add_argument("--bumper", type=float, metavar="S0",
                      help="flow-density: also draw the standstill policy's q = (1 - k (s0 + L))/T for this s0 [m]")
    plot.set_defaults(func=cmd_plot)

    from .sumo.prepare.models import ALL_MODELS

    cmp_ = add_command(sub, "compare", help="run the paper's law and SUMO's car-following models on one scenario")
    cmp_.add_argument("scenario", help="scenario TOML file")
    cmp_.add_argument("--out", required=True, help="folder for the run folders, comparison.csv and comparison.md")
    cmp_.add_argument("--force", action="store_true", help="replace an existing comparison folder --out whole")
    cmp_.add_argument("--models", nargs="+", metavar="MODEL",
                      help="models to run (default: all): " + ", ".join(ALL_MODELS))
    cmp_.add_argument("--step-length", type=float, help="override [simulation] step_length [s]")
    cmp_.add_argument("--end", type=float, help="override [simulation] end [s]")
    cmp_.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP)
    cmp_.add_argument("--start", choices=["shared", "equilibrium"],
                      help="override [controller] initial_state: SUMO models start from the paper's initial "
                           "state (shared) or on their own steady-state gap (equilibrium)")
    cmp_.add_argument("--sumocfg", metavar="FILE", help="a SUMO configuration: override [network] sumocfg")
    cmp_.add_argument("--no-progress", action="store_true", help="no per-model progress lines")
    cmp_.set_defaults(func=cmd_compare)
    return parser


def main(argv=None) -> int:
    """The command: its exit status.  A reader that goes away (``sumo-platoon --help | head``) ends it quietly.

    SIGTERM stops every command as Ctrl-C does, from its start: one line, exit status 1, and the part file
    of a write in progress removed.
    """
    from .io.interrupts import as_interrupted, signals_raise

    try:
        try:
            with signals_raise():
                return _dispatch(argv)
        finally:
            sys.stdout.flush()
    except BrokenPipeError:
        # Nobody reads stdout any more: point it at /dev/null so that the flush at exit does not fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_FAILED
    except KeyboardInterrupt as exc:
        print(as_interrupted(exc).describe(), file=sys.stderr)
        return EXIT_FAILED


def _dispatch(argv) -> int:
    from .io.interrupts import file_size_limit_as_error

    parser = build_parser()
    args = parser.parse_args(argv)
    file_size_limit_as_error()
    with warnings.catch_warnings():
        if not args.debug:   # numpy's overflow warnings on absurd inputs: the error line says it
            warnings.simplefilter("ignore", RuntimeWarning)
        return _run_command(args)


def _run_command(args) -> int:
    """The command, with every error a user can act on as lines and an exit status."""
    from .io.files import OutputError
    from .io.transaction import RunFolderError
    from .scenario import ScenarioError
    from .sumo.readouts.detectors import DetectorOutputError
    from .sumo.kernel import SumoError

    from .io.run_folder import FolderProblem

    try:
        return args.func(args)
    except (ScenarioError, FolderProblem) as exc:
        if args.debug:
            raise
        for line in exc.problems:
            print_error(line)
        return EXIT_USAGE
    except RunFolderError as exc:
        if args.debug:
            raise
        print_error(exc)
        return EXIT_USAGE
    except (SumoError, OutputError, DetectorOutputError) as exc:
        if args.debug:
            raise
        read_only = isinstance(exc, OutputError) and exc.read_only   # what the command was asked: exit 2
        print_error(f"{exc}" + (" (the folder is read-only)" if read_only else ""))
        return EXIT_USAGE if read_only else EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
