"""The identification itself, run in a worker process (``anyio.to_process``) so the API's
interpreter lock stays free: plain dicts and bytes in, plain dicts and bytes out.

The engine's :class:`core.errors.InputError` pickles with its location (file, line, column),
so the error of a bad log comes back from the worker process as it was raised (a 422 naming
the file, line and column).  Like multiprocessing's spawn, a new worker process first
re-imports the host's ``__main__`` file (as ``__mp_main__``): a script that serves the app must
keep its start-up under ``if __name__ == "__main__":`` (``tipover serve`` and uvicorn do).
Warm runs reuse the process.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import anyio.to_process

# Identifications are CPU-bound for seconds: at most this many worker processes at once.
_RUNS = anyio.CapacityLimiter(2)


def run_job(job: dict[str, Any]) -> dict[str, Any]:
    """In the worker process.  ``job``: ``system`` and ``prior`` documents, ``prior_source``
    (label for messages), ``offset`` (name, bytes), ``logs`` [(name, bytes)], ``options`` (as
    :meth:`IdentificationForm.options`).  Returns ``document`` (the new parameter file),
    ``report`` (JSON), ``html`` (UTF-8 bytes), ``logs`` [{name, role, sha256, n_samples}] and
    ``compute_s`` (s, reading + identification + report); raises the engine's InputError."""
    # imported here: only the worker process needs the identification engine (scipy etc.)
    from tipover.core.identification.logs import read_log, read_offset
    from tipover.core.identification.pipeline import IdentifyOptions, identify
    from tipover.core.identification.processing import ProcessingOptions
    from tipover.core.identification.report import report_dict, report_html
    from tipover.core.identification.result import params_document
    from tipover.core.model.system import load_system
    from tipover.core.parameters.parameter_set import parameters_from_dict

    t0 = time.perf_counter()
    system = load_system(job["system"])
    prior = parameters_from_dict(job["prior"], system, source=job["prior_source"])
    opts = job["options"]
    with tempfile.TemporaryDirectory(prefix="tipover-identify-") as tmp:
        # the readers memory-map files; names stay the uploads' own (they label every error)
        paths = []
        for i, (_, data) in enumerate([job["offset"], *job["logs"]]):
            paths.append(Path(tmp) / f"{i}.csv")
            paths[-1].write_bytes(data)
        offset = read_offset(paths[0], source=job["offset"][0])
        logs = [
            read_log(p, system.n_joints, source=name, joint_names=system.joint_names)
            for p, (name, _) in zip(paths[1:], job["logs"], strict=True)
        ]
        res = identify(
            system,
            prior,
            offset,
            logs,
            IdentifyOptions(
                model=opts["model"],
                physical=opts["physical"],
                processing=ProcessingOptions(cutoff_hz=opts["cutoff_hz"], period_s=opts["period_s"]),
            ),
        )
    files = [
        {"name": lg.source, "role": role, "sha256": lg.sha256, "n_samples": lg.n_samples}
        for lg, role in zip(
            [offset, *logs], ["offset", "identification"] + ["validation"] * (len(logs) - 1), strict=True
        )
    ]
    out = {
        "document": params_document(res),
        "report": report_dict(res),
        "html": report_html(res).encode(),
        "logs": files,
    }
    return out | {"compute_s": time.perf_counter() - t0}


async def identify_in_worker(job: dict[str, Any]) -> dict[str, Any]:
    """Run :func:`run_job` in a worker process; the engine's InputError is raised here (422)."""
    return await anyio.to_process.run_sync(run_job, job, limiter=_RUNS)
