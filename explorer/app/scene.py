"""The 3D scene of one client: each walking biped (legs, hip mass, feet), the ground or the rough
terrain's steps, footprints, and a camera that follows the hip.

The biped walks in the ``x``-``y`` plane of SPEC section 2 (``y`` up); in the scene ``y`` is the
scene's ``z`` (viser's up axis) and bipeds stand side by side along the scene's ``y``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .views import WalkView

__all__ = ["BipedScene", "leg_pose", "to_scene"]

Array = NDArray[np.float64]
LANE = 0.8  # m between the lanes of two compared bipeds
LEG_COLORS = ((40, 90, 200), (220, 120, 30))
SWING_COLORS = ((120, 160, 230), (240, 180, 110))


def to_scene(p: Array, lane: float = 0.0) -> Array:
    """Planar point ``(x, y)`` to the scene's ``(x, lane, y)``."""
    return np.array([float(p[0]), lane, float(p[1])])


def leg_pose(a: Array, b: Array) -> tuple[Array, tuple[float, float, float, float]]:
    """Midpoint and rotation (wxyz) of a cylinder (axis ``z``) from scene point ``a`` to ``b`` in the x-z plane."""
    d = b - a
    theta = math.atan2(float(d[0]), float(d[2]))
    return 0.5 * (a + b), (math.cos(theta / 2), 0.0, math.sin(theta / 2), 0.0)


class BipedScene:
    """The scene nodes of one client; :meth:`show` poses the bipeds at one sample each."""

    def __init__(self, scene: Any) -> None:
        self.scene = scene
        self._nodes: list[dict[str, Any]] = []
        self._ground: list[Any] = []
        scene.set_up_direction("+z")
        scene.add_light_ambient("/light/ambient", intensity=0.8)
        scene.add_light_directional("/light/sun", intensity=1.5, position=(2.0, -3.0, 5.0))

    def _clear(self) -> None:
        for nodes in self._nodes:
            for h in nodes.values():
                h.remove()
        for h in self._ground:
            h.remove()
        self._nodes, self._ground = [], []

    def build(self, views: list[WalkView]) -> None:
        """(Re)create the bipeds and the ground for these walks (one lane each)."""
        self._clear()
        for i, view in enumerate(views):
            lane = i * LANE
            L = view.leg_length
            r = 0.02 * L
            nodes = {
                "stance": self.scene.add_cylinder(f"/biped{i}/stance", radius=r, height=L, color=LEG_COLORS[i % 2]),
                "swing": self.scene.add_cylinder(f"/biped{i}/swing", radius=r, height=L, color=SWING_COLORS[i % 2]),
                "hip": self.scene.add_icosphere(f"/biped{i}/hip", radius=0.07 * L, color=(60, 60, 60)),
                "foot_a": self.scene.add_icosphere(f"/biped{i}/foot_a", radius=0.03 * L, color=(30, 30, 30)),
                "foot_b": self.scene.add_icosphere(f"/biped{i}/foot_b", radius=0.03 * L, color=(30, 30, 30)),
            }
            self._nodes.append(nodes)
            self._add_ground(view, lane, i)

    def _add_ground(self, view: WalkView, lane: float, i: int) -> None:
        feet = view.footholds
        x_end = float(max(view.hip[:, 0].max(), feet[:, 0].max())) + 1.0
        heights = feet[:, 1]
        if len(feet) > 1:  # flat or a constant slope: the footholds lie on one line
            fit = np.polyval(np.polyfit(feet[:, 0], heights, 1), feet[:, 0])
            flat = bool(np.all(np.abs(heights - fit) < 1e-9))
        else:
            flat = True
        shade = (190, 200, 190) if i == 0 else (200, 195, 180)
        if flat:
            # one slab under the whole walk (sloped for a passive gait on a downhill slope)
            x0 = -1.0
            a, b = np.array([x0, 0.0]), np.array([x_end, 0.0])
            if len(feet) > 1 and abs(feet[-1, 0] - feet[0, 0]) > 1e-9:
                slope = (feet[-1, 1] - feet[0, 1]) / (feet[-1, 0] - feet[0, 0])
                a[1], b[1] = feet[0, 1] + slope * (x0 - feet[0, 0]), feet[0, 1] + slope * (x_end - feet[0, 0])
            mid, wxyz = leg_pose(to_scene(a, lane), to_scene(b, lane))
            length = float(np.hypot(*(b - a)))
            # a box along the scene's x, tilted by the slope about y
            ang = math.atan2(float(b[1] - a[1]), float(b[0] - a[0]))
            self._ground.append(self.scene.add_box(
                f"/ground{i}/slab", dimensions=(length, 0.5, 0.02), color=shade,
                position=(float(mid[0]), lane, float(mid[2]) - 0.01),
                wxyz=(math.cos(-ang / 2), 0.0, math.sin(-ang / 2), 0.0)))
        else:
            # rough terrain: one step (box top at the foothold height) per foothold
            xs = [*feet[:, 0].tolist(), x_end]
            starts = [-1.0, *[0.5 * (xs[k] + xs[k + 1]) for k in range(len(feet) - 1)]]
            ends = [*starts[1:], x_end]
            for k, (x0, x1) in enumerate(zip(starts, ends)):
                top = float(heights[k])
                self._ground.append(self.scene.add_box(
                    f"/ground{i}/step{k}", dimensions=(x1 - x0, 0.5, 0.05), color=shade,
                    position=(0.5 * (x0 + x1), lane, top - 0.025)))
        pts = np.array([to_scene(f, lane) + np.array([0.0, 0.0, 0.002]) for f in feet], dtype=np.float32)
        self._ground.append(self.scene.add_point_cloud(f"/ground{i}/footprints", points=pts,
                                                       colors=(200, 40, 40), point_size=0.04, point_shape="circle"))

    def show(self, views: list[WalkView], samples: list[int]) -> None:
        """Pose biped ``i`` at sample ``samples[i]`` of ``views[i]``."""
        for i, (view, k) in enumerate(zip(views, samples)):
            if i >= len(self._nodes):
                break
            nodes, lane = self._nodes[i], i * LANE
            foot, hip = to_scene(view.stance[k], lane), to_scene(view.hip[k], lane)
            swing = to_scene(view.swing[k], lane)
            pos, rot = leg_pose(foot, hip)
            nodes["stance"].position, nodes["stance"].wxyz = pos, rot
            pos, rot = leg_pose(swing, hip)
            nodes["swing"].position, nodes["swing"].wxyz = pos, rot
            nodes["hip"].position = hip
            nodes["foot_a"].position = foot
            nodes["foot_b"].position = swing

    def follow(self, camera: Any, views: list[WalkView], samples: list[int]) -> None:
        """Point the client's camera at the first biped's hip, from the side."""
        if not views:
            return
        hip = to_scene(views[0].hip[samples[0]])
        centre = hip + np.array([0.0, 0.5 * LANE * (len(views) - 1), -0.4])
        camera.look_at = centre
        camera.position = centre + np.array([0.3, -3.2, 0.6])
