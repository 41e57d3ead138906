"""How long a map build takes where users meet it: ``groundmap map build`` and a plain library script.

``groundmap speed`` times ``Method.build_map`` inside its own process, which
has loaded everything already. A user builds a map either with the command
or with a script of their own (``methods.get(name).build_map(survey)``),
and the two once differed fivefold (the located thresholds' null searches
ran in worker processes only under the command). So each is run here as a
fresh process, as a user runs it, and the build's own seconds are read
back: the command's from the line it prints, the script's from what it
prints. Reading the survey and starting Python are not counted.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

from ...errors import UserError

#: What a user's script does: read the survey, build the map, nothing else (no worker processes asked for).
PLAIN_SCRIPT = """
import sys, time
from groundmap import methods, read_session
survey = read_session(sys.argv[2])
start = time.perf_counter()
methods.get(sys.argv[1]).build_map(survey)
print(f"build_map {time.perf_counter() - start:.3f}")
"""

_CLI_BUILT = re.compile(r"^built .* in ([0-9.]+) s$", re.MULTILINE)
_SCRIPT_BUILT = re.compile(r"^build_map ([0-9.]+)$", re.MULTILINE)


def _run(args: list[str], pattern: re.Pattern, what: str) -> float:
    done = subprocess.run([sys.executable, *args], capture_output=True, text=True, check=False)
    found = pattern.search(done.stdout)
    if done.returncode != 0 or found is None:
        raise UserError(f"{what} failed (exit {done.returncode}): {done.stderr.strip().splitlines()[-1:]}")
    return float(found.group(1))


def build_both_ways(method: str, survey_path) -> dict:
    """Seconds of the map build through ``groundmap map build`` and through a plain script.

    Parameters
    ----------
    method : str
        Registered method name.
    survey_path : path-like
        The survey session.

    Returns
    -------
    dict
        ``cli_s`` (what ``groundmap map build`` prints as its build time) and
        ``library_s`` (``build_map`` timed inside a plain script), each in a
        fresh process.
    """
    with tempfile.TemporaryDirectory() as folder:
        cli = _run(["-c", "from groundmap.cli._main import main; raise SystemExit(main())", "map", "build",
                    "--method", method, "--survey", str(survey_path), "--out", str(Path(folder) / "map.gmap")],
                   _CLI_BUILT, f"groundmap map build --method {method}")
    library = _run(["-c", PLAIN_SCRIPT, method, str(survey_path)], _SCRIPT_BUILT,
                   f"a plain script building the {method} map")
    return {"cli_s": cli, "library_s": library}
