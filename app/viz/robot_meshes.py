"""The robot's own meshes in the 3D scene: its URDF and meshes, drawn by viser's ``ViserUrdf``.

The URDF comes from the system revision's robot description package (``package_key``,
app/systems/package.py), unpacked once per process; ``yourdfpy`` loads it and its visual
meshes, and ``viser.extras.ViserUrdf`` adds one scene node per link under ``/robot`` and
poses them for a joint configuration.  yourdfpy parses with lxml: it only ever sees a URDF that
our importer parsed first with defusedxml (no entities, no DTD: the package's import refused
anything else), and its file names go through :func:`resolver`, which answers only files
inside the package.

Frames: ``/robot`` is the URDF's root link, placed at ``T_w_root = T_w_b T_b_root`` with S_b the
system's base link (the root unless the import re-rooted over fixed joints).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import viser

from tipover.core.model.system import RobotSystem


def resolver(root: Path, package_dirs: Sequence[Path], urdf_dir: Path) -> Callable[[str], str]:
    """yourdfpy's ``filename_handler``: ``package://NAME/rest`` -> the first ``DIR/NAME/rest``
    that exists, a relative name -> beside the URDF; anything outside ``root`` -> a name that
    does not exist (yourdfpy then skips that mesh)."""
    base = root.resolve()

    def inside(p: Path) -> str:
        q = p.resolve()
        return str(q) if q.is_relative_to(base) and q.is_file() else str(base / "missing-mesh")

    def handle(fname: str) -> str:
        if fname.startswith("package://"):
            rest = fname[len("package://") :]
            for d in package_dirs:
                if (d / rest).is_file():
                    return inside(d / rest)
            return str(base / "missing-mesh")
        if fname.startswith("file://"):
            fname = fname[len("file://") :]
        return inside(urdf_dir / fname)

    return handle


@dataclass(frozen=True, eq=False)
class RobotMeshes:
    """A loaded URDF (``yourdfpy.URDF``) with the map from our coordinates to its joints.

    ``cfg_of(q)`` (n,) coordinates -> yourdfpy's actuated-joint configuration: a coordinate
    by joint name, a held joint at its held value, any other at 0 (mimic joints follow their
    leader inside yourdfpy).
    """

    urdf: Any
    base_link: str

    def cfg_of(self, system: RobotSystem, q: np.ndarray) -> np.ndarray:
        held = dict(system.tree.held)
        index = {name: j for j, name in enumerate(system.joint_names)}
        return np.array(
            [
                float(q[index[name]]) if name in index else float(held.get(name, 0.0))
                for name in self.urdf.actuated_joint_names
            ]
        )

    def T_b_root(self) -> np.ndarray:
        """(4, 4) pose of the URDF's root link in the base link frame S_b (fixed joints only)."""
        T_root_b = np.asarray(self.urdf.get_transform(self.base_link, self.urdf.base_link), dtype=float)
        return np.linalg.inv(T_root_b)


def load_meshes(urdf_path: Path, root: Path, package_dirs: Sequence[Path], base_link: str) -> RobotMeshes:
    """The URDF at ``urdf_path`` inside the unpacked package ``root`` with its visual meshes."""
    import yourdfpy

    urdf = yourdfpy.URDF.load(
        str(urdf_path),
        build_scene_graph=True,
        load_meshes=True,
        build_collision_scene_graph=False,
        load_collision_meshes=False,
        filename_handler=resolver(root, package_dirs, urdf_path.parent),
    )
    return RobotMeshes(urdf, base_link)


PLATFORM_OPACITY = 0.3
"""The platform's own meshes are see-through: the support polygon and its coloured edges lie
under the platform's footprint (a wheeled base covers them from every view)."""


class _SeeThroughPlatform:
    """The scene as ViserUrdf sees it: meshes of the platform's links (``platform``) drawn
    see-through in their own colour, every other call passed on."""

    def __init__(self, scene: viser.SceneApi, platform: set[str]) -> None:
        self._scene, self._platform = scene, platform

    def __getattr__(self, name: str) -> Any:
        return getattr(self._scene, name)

    def add_mesh_trimesh(self, name: str, mesh: Any, **kwargs: Any) -> Any:
        link = name.rstrip("/").split("/")[-2]  # ViserUrdf names a mesh <root>/visual/.../<link>/<mesh>
        if link not in self._platform:
            return self._scene.add_mesh_trimesh(name, mesh, **kwargs)
        try:
            rgb = tuple(int(c) for c in mesh.visual.main_color[:3])
        except (AttributeError, ValueError, TypeError):
            rgb = (150, 160, 175)
        return self._scene.add_mesh_simple(
            name, mesh.vertices, mesh.faces, color=rgb, opacity=PLATFORM_OPACITY
        )


def add_meshes(
    scene: viser.SceneApi, meshes: RobotMeshes, carried_links: set[str]
) -> tuple[viser.FrameHandle, Any]:
    """``/robot`` and the URDF's links under it, the platform's (every link not in
    ``carried_links``) see-through; returns (the root frame, the ViserUrdf)."""
    from viser.extras import ViserUrdf

    frame = scene.add_frame("/robot", show_axes=False)
    platform = {str(name) for name in meshes.urdf.link_map} - carried_links
    target = SimpleNamespace(scene=_SeeThroughPlatform(scene, platform))
    drawn = ViserUrdf(target, meshes.urdf, root_node_name="/robot")  # type: ignore[arg-type]
    return frame, drawn
