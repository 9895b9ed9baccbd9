"""The child side of :mod:`sumo_platoon.sumo.process.child`: ``python -m sumo_platoon.sumo.run.child_entry SPEC``."""
from __future__ import annotations

import json
import sys
import traceback
from pathlib import Path

from ...io.files import write_json
from ...io.interrupts import as_interrupted, file_size_limit_as_error, signals_raise
from ...io.transaction import RunFolderError
from ...scenario import ScenarioError, load_scenario, validate
from ..process.child import result_path_of
from .hooks import default_hooks, hooks_by_name
from .supervision import run_scenario, run_succeeded


def run_spec(spec: dict) -> tuple[int, dict]:
    """Run one spec; its exit status and result (see :mod:`sumo_platoon.sumo.process.child`)."""
    try:
        with signals_raise():   # a signal before the run starts still gives a result
            if spec.get("scenario_data") is not None:
                sc = validate(spec["scenario_data"], spec.get("source", "<scenario>"))
            else:
                sc = load_scenario(spec["scenario"], spec.get("overrides") or {})
            hooks = hooks_by_name(spec["hooks"]) if spec.get("hooks") is not None else default_hooks()
        summary = run_scenario(sc, Path(spec["out_dir"]), progress=False, hooks=hooks,
                               force=bool(spec.get("force")), isolate=True)
        code = 0 if run_succeeded(summary) else 1
        return code, {"status": summary.status, "reason": summary.reason or "", "exit": code,
                      "error": summary.cause or ""}
    except ScenarioError as exc:
        return 2, {"status": "failed", "reason": "scenario_error", "exit": 2, "error": "; ".join(exc.problems)}
    except RunFolderError as exc:
        return 2, {"status": "failed", "reason": "scenario_error", "exit": 2, "error": str(exc)}
    except KeyboardInterrupt as exc:
        stop = as_interrupted(exc)
        return 1, {"status": "interrupted", "reason": stop.reason, "exit": 1,
                   "error": f"{stop.describe()} before the run started"}
    except BaseException as exc:  # the result must say why, whatever happened
        return 1, {"status": "failed", "reason": "error", "exit": 1, "error": f"{type(exc).__name__}: {exc}",
                   "traceback": traceback.format_exc()}


def main(spec_path: str) -> int:
    file_size_limit_as_error()
    spec_path = Path(spec_path)
    spec = json.loads(spec_path.read_text(encoding="utf-8"))
    code, result = run_spec(spec)
    write_json(result_path_of(spec_path), result)
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
