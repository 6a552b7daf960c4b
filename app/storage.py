"""Array blobs: trajectories as ``.npz`` (no pickles), timelines as Parquet."""

from __future__ import annotations

import io

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from core.trajectory import Trajectory, from_arrays


def trajectory_to_npz(traj: Trajectory) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, t=traj.t, q=traj.q, qd=traj.qd, qdd=traj.qdd)
    return buf.getvalue()


def trajectory_from_npz(blob: bytes, joint_names: tuple[str, ...] | None, source: str) -> Trajectory:
    with np.load(io.BytesIO(blob), allow_pickle=False) as z:
        return from_arrays(z["t"], z["q"], z["qd"], z["qdd"], joint_names=joint_names, source=source)


def timeline_to_parquet(columns: dict[str, np.ndarray]) -> bytes:
    from core.timeline_io import timeline_table

    sink = pa.BufferOutputStream()
    # no dictionary encoding (floats rarely repeat: it cost 10x the write time) and a fast codec
    pq.write_table(timeline_table(columns), sink, compression="lz4", use_dictionary=False)
    return sink.getvalue().to_pybytes()


def timeline_from_parquet(blob: bytes) -> pa.Table:
    return pq.read_table(pa.BufferReader(blob))
