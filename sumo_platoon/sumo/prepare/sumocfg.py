"""SUMO's command line for a scenario with a ``.sumocfg``, SUMO options of its own, or SUMO's fcd-output.

With ``[network] sumocfg`` SUMO is started with ``-c`` on that file, so every option the run does
not set (processing, routing, lateral resolution, devices...) is the config's, with its relative
paths resolved by SUMO itself; the scenario's files, times and seed (filled from the config by
the loader where the scenario does not set them) and the options the run owns
(:data:`~sumo_platoon.scenario.sumocfg.RUN_OWNED`) are given on the command line, which SUMO lets
override a config.  Output files the config names are written into the run folder instead of
beside the config (which may be inside the installed eclipse-sumo package).

``[sumo] options`` come last; ``[output] fcd`` adds SUMO's own fcd-output.
"""
from __future__ import annotations

from pathlib import Path

from ...io.files import write_text
from ...scenario.sumocfg import SumoConfig, read_sumocfg

#: The additional file that stands for "none" when a scenario leaves out a config's additional files
#: (SUMO refuses an empty ``--additional-files``).
NO_ADDITIONAL = "no_additional.add.xml"
#: SUMO's own fcd-output in the run folder (``[output] fcd``).
FCD_FILE = "fcd.xml"


def is_output_file_option(name: str) -> bool:
    """Options that name an output file: ``*-output`` and ``*-dump`` (``tripinfo-output``, ``netstate-dump``...)."""
    return name.endswith("-output") or name.endswith("-dump")


def scenario_arguments(p, cmd: list[str]) -> list[str]:
    """What a prepared run ``p`` adds to SUMO's command ``cmd``: the config, the fcd-output, ``[sumo] options``."""
    return config_arguments(p, "--additional-files" in cmd) + output_arguments(p) + extra_arguments(p)


def config_arguments(p, additional: bool) -> list[str]:
    """``-c CONFIG`` and what a run must override of it; ``additional``: whether the run passes additional files."""
    sc = p.scenario
    if not sc.network.sumocfg:
        return []
    config = read_sumocfg(sc.network.sumocfg)
    args = ["-c", str(config.path)]
    if config.options.get("random", "false").lower() in ("true", "1", "yes", "on", "x"):
        args += ["--random", "false"]   # the run's seed decides: runs are reproducible
    if config.options.get("additional-files") and not additional:
        args += ["--additional-files", str(_no_additional(p.out_dir))]
    return args + redirected_outputs(config, p.out_dir)


def redirected_outputs(config: SumoConfig, out_dir: Path) -> list[str]:
    """The config's output files, written into the run folder under their own names."""
    args = []
    for name, value in config.options.items():
        if not is_output_file_option(name) or name in ("collision-output", "tripinfo-output") \
                or value.lower() in ("true", "false"):
            continue
        files = [Path(f).name for f in config.files(name) if f not in ("stdout", "stderr", "/dev/null")]
        if files:
            args += [f"--{name}", ",".join(str(Path(out_dir) / f) for f in files)]
    return args


def _no_additional(out_dir: Path) -> Path:
    path = Path(out_dir) / NO_ADDITIONAL
    write_text(path, "<additional/>\n")
    return path


def output_arguments(p) -> list[str]:
    """SUMO's fcd-output of ``[output] fcd``: the platoon vehicles alone, or every vehicle."""
    fcd = p.scenario.output.fcd
    if fcd == "none":
        return []
    args = ["--fcd-output", str(Path(p.out_dir) / FCD_FILE)]
    if fcd == "platoon":
        args += ["--device.fcd.explicit", ",".join(i for pp in p.platoons for i in pp.ids)]
    return args


def extra_arguments(p) -> list[str]:
    """``[sumo] options``, as written."""
    return list(p.scenario.sumo.options)
