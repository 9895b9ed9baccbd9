"""The child side of :mod:`sumo_platoon.sumo.child`: ``python -m sumo_platoon.sumo.child_entry SPEC``."""
from __future__ import annotations

import json
import sys
import traceback
from pathlib import Path

from ..io.files import write_json
from ..scenario import ScenarioError, load_scenario, validate
from .hooks import default_hooks, hooks_by_name
from .run import run_scenario, run_succeeded


def main(spec_path: str) -> int:
    spec_path = Path(spec_path)
    spec = json.loads(spec_path.read_text(encoding="utf-8"))
    result_path = spec_path.with_name("result.json")
    try:
        if spec.get("scenario_data") is not None:
            sc = validate(spec["scenario_data"], spec.get("source", "<scenario>"))
        else:
            sc = load_scenario(spec["scenario"], spec.get("overrides") or {})
        hooks = hooks_by_name(spec["hooks"]) if spec.get("hooks") is not None else default_hooks()
        summary = run_scenario(sc, Path(spec["out_dir"]), progress=False, hooks=hooks)
        code = 0 if run_succeeded(summary) else 1
        result = {"status": summary["status"], "exit": code, "error": summary.get("cause") or ""}
    except ScenarioError as exc:
        code, result = 2, {"status": "scenario_error", "exit": 2, "error": "; ".join(exc.problems)}
    except BaseException as exc:  # the result must say why, whatever happened
        code = 1
        result = {"status": "error", "exit": 1, "error": f"{type(exc).__name__}: {exc}",
                  "traceback": traceback.format_exc()}
    write_json(result_path, result)
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
