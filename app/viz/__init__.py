"""The 3D scene of an analysis with viser: recorded for the analysis page, or live.

- :mod:`app.viz.scene`: :class:`SceneInput`, :func:`build_static`, :func:`update_frame`;
- :mod:`app.viz.recording`: :func:`record_scene` -> ``.viser`` bytes for viser's client;
- :mod:`app.viz.live`: :func:`start_live` -> a live server with dropdown, slider, timeline;
- :mod:`app.viz.stored`: a stored analysis's SceneInput (:func:`scene_input`) and its recording,
  made once and kept (:func:`record`, :func:`next_without_scene`) — not imported here (it
  needs the database models).

See docs/viz.md.
"""

from tipover.app.viz.live import LiveScene, start_live
from tipover.app.viz.recording import record_scene
from tipover.app.viz.scene import SceneInput, build_static, update_frame

__all__ = ["LiveScene", "SceneInput", "build_static", "record_scene", "start_live", "update_frame"]
