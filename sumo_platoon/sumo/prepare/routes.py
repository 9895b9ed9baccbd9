"""The platoon's route file: vehicle types and every member inserted exactly at its initial state."""
from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

from ...io.files import write_text
from .models import vtype_attributes


def vtype_id(pp, several: bool) -> str:
    """The vType of a prepared platoon: ``platoon_type``, or ``<id>_type`` when there are several."""
    return f"{pp.config.id}_type" if several else "platoon_type"


def write_routes(path: Path, platoons, model: str = "paper", action_step_length: float | None = None, *,
                 depart: float, top_speed: float = 0.0, speed_ratio: float = 1.0) -> Path:
    """SUMO route file inserting every prepared platoon exactly at (x0, y0) at time ``depart`` [s].

    Each vehicle's route starts on the edge its front is on, with
    ``insertionChecks="none"`` so SUMO does not shift or delay anyone.
    ``top_speed`` [m/s] is the highest speed the scenario asks for: the
    vTypes' maxSpeed follows it; ``speed_ratio`` is the largest initial
    speed over its lane's limit: the paper vType's speedFactor follows it.
    """
    several = len(platoons) > 1
    when = "0" if depart == 0 else repr(float(depart))
    lines = ["<routes>"]
    for pp in platoons:
        attrs = " ".join(f'{a}={quoteattr(str(v))}' for a, v in vtype_attributes(
            model, pp.config, action_step_length, top_speed, speed_ratio).items())
        lines.append(f'    <vType id={quoteattr(vtype_id(pp, several))} {attrs}/>')
    for pp in platoons:
        vtype = quoteattr(vtype_id(pp, several))
        geometry = pp.geometry
        k, pos = geometry.locate(pp.x0)
        for vid, ki, p, y in zip(pp.ids, k, pos, pp.y0):
            edges = escape(" ".join(geometry.edges[ki:]))
            lines.append(
                f'    <vehicle id={quoteattr(vid)} type={vtype} depart="{when}" departPos="{p:.9f}" '
                f'departSpeed="{y:.9f}" departLane="{geometry.lane_index[ki]}" insertionChecks="none">'
                f'<route edges="{edges}"/></vehicle>')
    lines.append("</routes>")
    write_text(path, "\n".join(lines) + "\n")
    return Path(path)
