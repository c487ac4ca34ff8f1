"""Exact clearance of the moving robot to the obstacles (coal distances, no padding)."""

from __future__ import annotations

import math

import coal
import numpy as np

from urrrt.collision.scene import Scene
from urrrt.kinematics.robot import joint_axis_local


def _invariant(scene: Scene, link: int, obstacle: int) -> bool:
    """True when the distance of robot geometry ``link`` to ``obstacle`` cannot change.

    A geometry carried by the first joint only turns about that joint's axis; its
    distance to a half-space whose normal is parallel to that axis (a floor under a
    vertical base axis) is the same in every configuration.
    """
    objs = scene.geometry_objects
    geom = objs[obstacle].geometry
    if objs[link].parentJoint != 1 or not isinstance(geom, coal.Halfspace):
        return False
    model = scene.robot.model
    axis = model.jointPlacements[1].rotation @ joint_axis_local(model, 1)
    normal = objs[obstacle].placement.rotation @ np.asarray(geom.n, dtype=float)
    return bool(np.linalg.norm(np.cross(axis, normal)) < 1e-9)


class ObstacleClearance:
    """Exact distance (m) from the *moving* robot geometry (and tool) to the obstacles.

    The fixed base is left out: its distance to an obstacle is the same in every
    configuration, so it says nothing about a configuration or a trajectory.  With
    ``varying_only`` every other pair whose distance cannot change is left out too
    (see :func:`_invariant`): that is the clearance that tells configurations apart.
    Holds its own pinocchio/coal workspaces; not thread-safe.
    """

    def __init__(self, scene: Scene, *, varying_only: bool = False) -> None:
        table = scene.pair_table
        self.scene = scene
        #: (P',) int64 the robot-obstacle pairs measured (the fixed base has none)
        self.pairs = table.n_self + np.arange(len(table.link), dtype=np.int64)
        if varying_only:  # only a half-space can be invariant: look at those alone
            keep = np.ones(len(self.pairs), dtype=bool)
            for i in np.flatnonzero([isinstance(obj.geometry, coal.Halfspace) for obj in
                                     scene.obstacle_geometry.objects]).tolist():
                for j in np.flatnonzero(table.obstacle == i).tolist():
                    keep[j] = not _invariant(scene, int(table.link[j]), table.n_robot + i)
            self.pairs = self.pairs[keep]
        self._queries = scene.unpadded().queries()

    def __call__(self, q: np.ndarray) -> tuple[float, str, str]:
        """(distance m, link, obstacle) at q (6,) rad; (inf, "", "") without obstacles."""
        self._queries.place(np.asarray(q, dtype=float))
        best, best_k = self._queries.nearest(self.pairs)
        if best_k < 0:
            return math.inf, "", ""
        names = self.scene.pair_names(best_k)
        return float(best), names.first, names.second
