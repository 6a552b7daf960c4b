"""``tipover warm-up``: compile (or load) every numba kernel of the engine into numba's on-disk
cache, for every signature the program uses, so that no later run compiles.

numba compiles a ``cache=True`` kernel on its first call with a new *signature* (the types of
its arguments: dtype, dimensions, layout and the read-only flag of every array) and keeps the
machine code in ``__pycache__`` beside the source, or in ``NUMBA_CACHE_DIR``; an entry is keyed
on the source file's path and content (a SHA-256 in numba 0.68, not its mtime: a copied tree
keeps its cache), the signature and the CPU (name and features), so it holds until a kernel
file is edited or the cache is used on another CPU model.  The engine's hot path is compiled
ahead (C, :mod:`core.engine`); what numba still compiles (the band, Force-Angle/ZMP) costs its
first use ~10 s on an empty cache, ~0.5 s of loading on a warm one.

The warm-up does not call the kernels itself: it runs the engine's own entry points
(:func:`core.analysis.analyze` with each kind of input, :func:`core.advisor.advice.advise`, the
identification's wrench, the workers' :func:`core.analysis.warm_up`) on a tiny trajectory of the
kinds the readers produce (read-only arrays), so every wrapper passes its kernel exactly the
argument types it passes in a real run, whatever the kernels' internals become.
:func:`kernel_signatures` lists what is compiled; the tests hold a real run after the warm-up to
zero cache misses.

``tipover warm-up [--system F] [--params F] [--json]``: prints each step's time and, per kernel,
its signatures and how many were compiled or loaded from the cache.
"""

from __future__ import annotations

import argparse
import importlib
import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

CORE = Path(__file__).resolve().parents[1]
SAMPLES = 12
"""Samples of the warm-up trajectory (10 ms apart): enough for every reader rule and derivative."""


def kernel_modules() -> tuple[str, ...]:
    """The modules of ``core`` that define numba kernels (their source says ``numba.njit``)."""
    names = []
    for path in sorted(CORE.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        if "numba.njit" in text or "@njit" in text:
            parts = path.relative_to(CORE).with_suffix("").parts
            names.append(".".join(("tipover", "core", *parts)))
    return tuple(names)


def kernels() -> dict[str, Any]:
    """Every numba dispatcher of :func:`kernel_modules` that is compiled on its own:
    ``"module.name" -> dispatcher`` (helpers with ``inline="always"`` are compiled into their
    callers and have no code of their own)."""
    from numba.core.registry import CPUDispatcher

    out = {}
    for name in kernel_modules():
        module = importlib.import_module(name)
        for attr, obj in vars(module).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == module.__name__:
                if obj.targetoptions.get("inline", "never") != "always":
                    out[f"{name.removeprefix('tipover.core.')}.{attr}"] = obj
    return out


def kernel_signatures() -> dict[str, list[str]]:
    """``"module.kernel" -> [signature, ...]`` compiled or loaded in this process so far."""
    return {name: sorted(str(s) for s in k.signatures) for name, k in kernels().items()}


def cache_counts() -> dict[str, tuple[int, int]]:
    """``"module.kernel" -> (signatures loaded from numba's cache, signatures compiled)`` in
    this process so far (numba's ``Dispatcher.stats``)."""
    out = {}
    for name, k in kernels().items():
        hits, misses = k.stats.cache_hits, k.stats.cache_misses
        out[name] = (sum(hits.values()), sum(misses.values()))
    return out


@dataclass
class WarmUpReport:
    """steps : (name, seconds) in order; kernels : ``"module.kernel" -> (loaded, compiled,
    signatures)`` after the warm-up."""

    steps: list[tuple[str, float]] = field(default_factory=list)
    kernels: dict[str, tuple[int, int, int]] = field(default_factory=dict)

    @property
    def seconds(self) -> float:
        return sum(s for _, s in self.steps)

    def to_dict(self) -> dict[str, Any]:
        return {
            "seconds": round(self.seconds, 3),
            "steps": [{"step": n, "seconds": round(s, 3)} for n, s in self.steps],
            "kernels": {
                n: {"loaded": lo, "compiled": co, "signatures": si}
                for n, (lo, co, si) in self.kernels.items()
            },
        }

    def lines(self) -> Iterator[str]:
        """Human-readable: one line per step, one per kernel, a total."""
        for name, s in self.steps:
            yield f"{s:7.2f} s  {name}"
        for name, (loaded, compiled, sigs) in self.kernels.items():
            yield f"  {name}: {sigs} signature(s), {compiled} compiled, {loaded} loaded from the cache"
        total = sum(c for _, c, _ in self.kernels.values())
        yield f"{self.seconds:7.2f} s  in all ({total} signature(s) compiled)"


def _trajectory(system: Any, **extra: Any) -> Any:
    """A tiny trajectory as the readers make it (read-only arrays, :func:`core.motion.readers.from_arrays`):
    every joint moving, the given platform path / attitude / payloads."""
    from tipover.core.motion.readers import from_arrays

    n = system.n_joints
    t = np.arange(SAMPLES) * 0.01
    w = np.linspace(0.5, 1.5, n)
    q = 0.1 * np.sin(np.outer(t, w))
    qd = 0.1 * w * np.cos(np.outer(t, w))
    qdd = -0.1 * w**2 * np.sin(np.outer(t, w))
    return from_arrays(t, q, qd, qdd, joint_names=system.joint_names, source="warm-up", **extra)


def steps(system: Any, params: Any) -> list[tuple[str, Callable[[], object]]]:
    """The warm-up's steps, each a real call of the engine on tiny inputs: what the first
    ``tipover analyze`` and a service worker need first, then every other kind
    of input (payloads, a floor slope, a per-sample attitude, each platform path, parameter
    spreads), the advisor, identification and the workers' warm-up."""
    from tipover.core import analysis
    from tipover.core.advisor.advice import advise
    from tipover.core.advisor.margins import Margin
    from tipover.core.advisor.payload import advise_payload
    from tipover.core.advisor.slope import advise_slope
    from tipover.core.advisor.speed import advise_speed
    from tipover.core.analysis import AnalysisOptions, analyze
    from tipover.core.mechanics.dynamics import base_wrench
    from tipover.core.model.payload import make_payload
    from tipover.core.motion.platform_path import PlatformPath
    from tipover.core.parameters.parameter_set import parameters_from_dict

    traj = _trajectory(system)
    t = traj.t
    payload = make_payload(1.0, (0.0, 0.0, 0.05), t_grasp=float(t[2]), t_release=float(t[-3]))
    still = np.zeros((len(t), 1))
    pose = np.hstack([0.1 * t[:, None], still, 0.05 * t[:, None]])
    twist = np.hstack([0.1 + still, 0.05 + still])
    wheels = np.hstack([t[:, None], 1.1 * t[:, None]])
    spreads = parameters_from_dict(
        {"format": "wrench", "values": params.grouped_dict(), "std": {params.grouping.names[-1]: 0.01}},
        system,
        source="warm-up",
    )
    first = AnalysisOptions(nominal="first")
    nominal = AnalysisOptions(nominal=1.0)  # any alpha at the first sample

    def streaming() -> None:  # core.stability.streaming: a file analysed chunk by chunk
        import tempfile

        from tipover.core.motion.chunks import open_chunks
        from tipover.core.stability.streaming import analyze_stream

        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / "warm-up.csv"
            names = [f"{p}{j + 1}" for p in ("q", "qd", "qdd") for j in range(system.n_joints)]
            rows = np.column_stack([t, traj.q, traj.qd, traj.qdd])
            np.savetxt(path, rows, delimiter=",", header=",".join(["t", *names]), comments="")
            src = open_chunks(path, joint_names=system.joint_names)
            analyze_stream(system, params, src, chunk_rows=SAMPLES // 2, out=Path(d) / "timeline.parquet")

    def identification() -> None:  # core.identification: the wrench of logs (writable arrays)
        q = np.array(traj.q)
        base_wrench(system, np.array(params.p_std), q, np.array(traj.qd), np.array(traj.qdd))

    def analysis_advice() -> None:  # what the service computes with every analysis
        advise_speed(system, params, traj, Margin())
        advise_payload(system, params, traj, (0.0, 0.0, 0.0), Margin())
        advise_slope(system, params, traj, Margin())

    return [
        ("analyze", lambda: analyze(system, params, traj, first)),
        ("workers' warm-up (core.analysis.warm_up)", lambda: analysis.warm_up(system)),
        ("an analysis's advice (speed, payload, slope)", analysis_advice),
        (
            "analyze with a payload",
            lambda: analyze(system, params, traj, AnalysisOptions(payloads=(payload,))),
        ),
        (
            "analyze on a slope",
            lambda: analyze(system, params, traj, AnalysisOptions(floor_slope_deg=(2.0, 3.0))),
        ),
        (
            "analyze with an attitude per sample",
            lambda: analyze(system, params, _trajectory(system, attitude=np.full((len(t), 2), 0.02)), first),
        ),
        *(
            (
                f"analyze, platform path ({kind})",
                lambda kind=kind, v=v: analyze(
                    system, params, _trajectory(system, platform=PlatformPath(kind, v, "warm-up")), nominal
                ),
            )
            for kind, v in (("pose", pose), ("twist", twist), ("wheels", wheels))
        ),
        ("analyze with parameter spreads", lambda: analyze(system, spreads, traj, first)),
        ("advise", lambda: advise(system, spreads, traj, Margin("mm", 1.0))),
        (
            "advise, payload schedule and platform",
            lambda: advise(
                system,
                params,
                _trajectory(system, platform=PlatformPath("twist", twist, "warm-up"), payloads=(payload,)),
                Margin(),
                1.0,
            ),
        ),
        ("streaming analysis", streaming),
        ("identification's wrench", identification),
    ]


def warm_up(
    system: Any = None,
    params: Any = None,
    *,
    progress: Callable[[str, float], None] | None = None,
) -> WarmUpReport:
    """Run :func:`steps` (the default system and its parameters when None); ``progress`` is
    called with each step's name and seconds.  Returns what was compiled and loaded."""
    from tipover.core.model.system import load_system
    from tipover.core.parameters.parameter_set import load_parameters

    report = WarmUpReport()
    t0 = time.perf_counter()
    system = system if system is not None else load_system()
    params = params if params is not None else load_parameters(None, system)
    report.steps.append(("import and load the system", time.perf_counter() - t0))
    for name, run in steps(system, params):
        t0 = time.perf_counter()
        run()
        report.steps.append((name, time.perf_counter() - t0))
        if progress is not None:
            progress(name, report.steps[-1][1])
    counts, signatures = cache_counts(), kernel_signatures()
    report.kernels = {n: (*counts[n], len(signatures[n])) for n in counts}
    return report


def add_warmup_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``warm-up`` subcommand."""
    a = sub.add_parser(
        "warm-up",
        help="compile the engine's kernels into numba's cache (NUMBA_CACHE_DIR) for every signature used",
        description=__doc__.split("\n\n")[0] if __doc__ else None,
    )
    a.add_argument("--system", help="system JSON (default: built-in Roberta P80.800 on Adept Lynx)")
    a.add_argument("--params", help="parameter JSON (default: the system's or the reference set)")
    a.add_argument("--json", action="store_true", help="print the report as JSON")
    a.set_defaults(run=warmup_command)


def warmup_command(args: argparse.Namespace) -> int:
    import os

    from tipover.core.model.system import load_system
    from tipover.core.parameters.parameter_set import load_parameters

    system = load_system(args.system)
    params = load_parameters(args.params, system)
    report = warm_up(system, params)
    if args.json:
        print(json.dumps(report.to_dict() | {"cache_dir": os.environ.get("NUMBA_CACHE_DIR")}, indent=2))
    else:
        where = os.environ.get("NUMBA_CACHE_DIR") or "__pycache__ beside the kernels"
        print(f"numba cache: {where}")
        for line in report.lines():
            print(line)
    return 0
