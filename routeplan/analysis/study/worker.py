"""``python -m routeplan.analysis.study.worker``: run one batch in this process's main thread.

Reads ``{"config": ..., "trials": [...]}`` as JSON on stdin and writes one JSON row per
line on stdout as soon as each trial finishes (used by the Dask backend, whose tasks
run on threads that cannot take the timeout's ``SIGALRM``).
"""

from __future__ import annotations

import json
import sys


def main():
    from .runner import run_trial
    from .spec import StudySpec

    job = json.loads(sys.stdin.read())
    spec = StudySpec.model_validate(job["config"])
    for t in job["trials"]:
        for row in run_trial(spec, t):
            sys.stdout.write(json.dumps(row) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
