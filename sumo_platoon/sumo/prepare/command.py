"""The SUMO command line of a scenario run."""
from __future__ import annotations

from pathlib import Path

from .network import sumo_binary

#: SUMO options that take a comma-separated list and may be given only once.
LIST_OPTIONS = ("--additional-files", "--route-files")


def sumo_command(p, gui: bool = False) -> list[str]:
    """SUMO's command for a prepared run ``p``: its files, time, seed, and collisions reported, never teleported."""
    sc = p.scenario
    sim = sc.simulation
    routes = ",".join([str(p.routes_path), *sc.traffic.routes])
    cmd = [sumo_binary("sumo-gui" if gui else "sumo"), "--net-file", str(p.net_path), "--route-files", routes,
           "--begin", _time(sim.begin), "--end", repr(float(sim.end)), "--step-length", repr(float(sim.step_length)),
           "--seed", str(sim.seed),
           "--collision.action", "warn", "--collision.mingap-factor", "0", "--collision.check-junctions", "true",
           "--collision-output", str(p.out_dir / "collisions.xml"),
           "--tripinfo-output", str(p.out_dir / "tripinfo.xml"),
           "--time-to-teleport", "-1", "--no-step-log", "true", "--log", str(p.out_dir / "sumo.log")]
    if sim.integrator == "ballistic":
        cmd += ["--step-method.ballistic", "true"]
    if sc.traffic.additional:
        cmd += ["--additional-files", ",".join(sc.traffic.additional)]
    return cmd


def _time(t: float) -> str:
    return "0" if t == 0 else repr(float(t))


def merge_list_options(cmd: list[str]) -> list[str]:
    """Join repeated list options (several hooks adding additional files) into one, in order.

    SUMO refuses an option given twice.
    """
    out, merged = [], {}
    i = 0
    while i < len(cmd):
        if cmd[i] in LIST_OPTIONS and i + 1 < len(cmd):
            if cmd[i] in merged:
                out[merged[cmd[i]]] += "," + cmd[i + 1]
            else:
                out += [cmd[i], cmd[i + 1]]
                merged[cmd[i]] = len(out) - 1
            i += 2
        else:
            out.append(cmd[i])
            i += 1
    return out


def portable_command(cmd: list[str], out_dir: Path) -> list[str]:
    """The SUMO command with paths inside the run folder written relative to it.

    ``summary.json`` then does not depend on where the run folder lies; the exact
    command is in ``sumo_command.txt``.
    """
    roots = sorted({str(Path(out_dir)), str(Path(out_dir).resolve())}, key=len, reverse=True)

    def rel(arg: str) -> str:
        parts = arg.split(",")
        for root in roots:
            parts = ["./" + a[len(root) + 1:] if a.startswith(root + "/") else a for a in parts]
        return ",".join(parts)

    return [rel(a) for a in cmd]


def relocated_command(cmd: list[str], old_dir: Path, new_dir: Path) -> list[str]:
    """The SUMO command with paths inside ``old_dir`` (a staging folder) written inside ``new_dir``.

    A run works in a staging folder that is moved into place when it ends;
    ``sumo_command.txt`` names the files where they end up.
    """
    old, new = str(Path(old_dir)), str(Path(new_dir))
    if old == new:
        return list(cmd)

    def move(arg: str) -> str:
        return ",".join(new + a[len(old):] if a == old or a.startswith(old + "/") else a for a in arg.split(","))

    return [move(a) for a in cmd]
