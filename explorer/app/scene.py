"""The 3D scene of one client: each walking biped (legs, hip mass, feet; red where a walk fell), the
ground or the rough terrain's steps, footprints, all under one frame ``/world`` that slides under the
camera to keep the first biped in view (*Camera follows*), while the camera stays the user's.

The biped walks in the ``x``-``y`` plane of docs/conventions.md (``y`` up); in the scene ``y`` is the
scene's ``z`` (viser's up axis) and bipeds stand side by side along the scene's ``y``.

The scene is lit cheaply: one ambient and one directional light of its own, no shadows, no
environment map (viser's defaults are a three-cascade shadow-casting light and an image-based
environment). Where WebGL runs in software (a browser without a GPU, the headless tests) every 3D
frame costs the page tens of milliseconds, and viser's defaults made frames about three times
dearer, which held up every other update of the page, the plots included.
:meth:`BipedScene.build` keeps the nodes that a new walk does not change.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .views import ShownWalk

__all__ = ["BipedScene", "leg_pose", "to_scene", "frame_arrows", "ground_boxes", "place_ground", "camera_view",
           "aim_camera", "camera_shape", "frame_points", "project", "view_basis", "two_link_arrows",
           "two_link_height", "two_link_span", "INITIAL_ASPECT", "ARROW_LENGTH", "LANE", "GROUND_SHADES"]

Array = NDArray[np.float64]
LANE = 0.8  # m between the lanes of two compared bipeds
LEG_COLORS = ((40, 90, 200), (220, 120, 30))
SWING_COLORS = ((120, 160, 230), (240, 180, 110))
FALLEN_COLOR = (215, 25, 25)  # a biped at the end of a walk that fell
CAMERA_OFFSET = np.array([0.3, -3.2, 0.6])  # the direction the camera looks from (from the side, a little above)
DEFAULT_FOV = math.radians(75.0)  # viser's vertical field of view, until the page reports its own
FRAME_MARGIN = 0.15  # of the bipeds' height: the room left around them in a framed view
FRAME_REACH = 0.5  # of the bipeds' height: how far ahead of and behind the hip a framed view shows
HIP_RADIUS = 0.07  # of the leg: the two-link's hip ball
INITIAL_ASPECT = 0.6  # the 3D view's width over height between the docked panels of a 1500 x 950 page
ROUGH_SHADE = 0.9  # every other step of rough ground is this much darker (each foothold's step stands out)
ARROW_LENGTH = 0.35  # m: the drawn length of each of the Y, Yp arrows (their directions are what they show)
ARROW_COLORS = ((20, 150, 60), (150, 40, 170))  # Y, Yp
GROUND_SHADES = ((190, 200, 190), (200, 195, 180))  # the first lane's ground, the second's
ARROW_FRONT = -0.12  # m along the scene's y: the arrows stand in front of the hip ball (the camera looks along +y)


def frame_arrows(hip: Array, Y: Array, Yp: Array, length: float = ARROW_LENGTH) -> Array:
    """The Y and Yp arrows at scene point ``hip``, shape (2, 2, 3) (start, end): a direction
    ``(dq1, dq2)`` of the configuration plane is drawn with ``dq1`` along the walk (the scene's ``x``)
    and ``dq2`` up (the scene's ``z``), each arrow scaled to ``length``."""
    out = np.empty((2, 2, 3))
    for i, v in enumerate((np.ravel(Y)[:2], np.ravel(Yp)[:2])):
        d = np.array([float(v[0]), 0.0, float(v[1])])
        norm = float(np.linalg.norm(d))
        out[i, 0] = hip + np.array([0.0, ARROW_FRONT, 0.0])
        out[i, 1] = out[i, 0] + (length * d / norm if norm > 0 else 0.0)
    return out


def to_scene(p: Array, lane: float = 0.0) -> Array:
    """Planar point ``(x, y)`` to the scene's ``(x, lane, y)``."""
    return np.array([float(p[0]), lane, float(p[1])])


def leg_pose(a: Array, b: Array) -> tuple[Array, tuple[float, float, float, float]]:
    """Midpoint and rotation (wxyz) of a cylinder (axis ``z``) from scene point ``a`` to ``b`` in the x-z plane."""
    d = b - a
    theta = math.atan2(float(d[0]), float(d[2]))
    return 0.5 * (a + b), (math.cos(theta / 2), 0.0, math.sin(theta / 2), 0.0)


def ground_boxes(feet: Array, x_end: float, lane: float, prefix: str) -> list[tuple[str, Any, Any, Any]]:
    """The ground under the footholds ``feet`` (rows ``(x, y)``, m) up to ``x_end``, in the lane at scene ``y =
    lane``, as boxes ``(name, dimensions, position, wxyz)`` named under ``prefix``: one slab under the whole walk
    where the footholds lie on one line (flat, or a constant downhill slope), else one step per foothold with its
    top at the foothold's height."""
    heights = feet[:, 1]
    if len(feet) > 1:  # flat or a constant slope: the footholds lie on one line
        fit = np.polyval(np.polyfit(feet[:, 0], heights, 1), feet[:, 0])
        flat = bool(np.all(np.abs(heights - fit) < 1e-9))
    else:
        flat = True
    if flat:
        x0 = -1.0
        a, b = np.array([x0, 0.0]), np.array([x_end, 0.0])
        if len(feet) > 1 and abs(feet[-1, 0] - feet[0, 0]) > 1e-9:
            slope = (feet[-1, 1] - feet[0, 1]) / (feet[-1, 0] - feet[0, 0])
            a[1], b[1] = feet[0, 1] + slope * (x0 - feet[0, 0]), feet[0, 1] + slope * (x_end - feet[0, 0])
        mid, _ = leg_pose(to_scene(a, lane), to_scene(b, lane))
        length = float(np.hypot(*(b - a)))
        ang = math.atan2(float(b[1] - a[1]), float(b[0] - a[0]))  # tilted by the slope about y
        return [(f"{prefix}/slab", (length, 0.5, 0.02), (float(mid[0]), lane, float(mid[2]) - 0.01),
                 (math.cos(-ang / 2), 0.0, math.sin(-ang / 2), 0.0))]
    xs = [*feet[:, 0].tolist(), x_end]
    starts = [-1.0, *[0.5 * (xs[k] + xs[k + 1]) for k in range(len(feet) - 1)]]
    ends = [*starts[1:], x_end]
    return [(f"{prefix}/step{k}", (x1 - x0, 0.5, 0.05), (0.5 * (x0 + x1), lane, float(heights[k]) - 0.025),
             (1.0, 0.0, 0.0, 0.0)) for k, (x0, x1) in enumerate(zip(starts, ends))]


def place_ground(scene: Any, old: list[Any], feet: Array, x_end: float, lane: float, prefix: str,
                 shade: tuple[int, int, int]) -> list[Any]:
    """The ground of :func:`ground_boxes` and a footprint at each foothold, as scene nodes under ``prefix``: the
    ``old`` nodes moved and resized where the new ground needs the same boxes and as many footprints (a new walk on
    the same kind of terrain), else new nodes (the old ones removed). Returns the nodes, the footprints last."""
    boxes = ground_boxes(feet, x_end, lane, prefix)
    pts = np.array([to_scene(f, lane) + np.array([0.0, 0.0, 0.002]) for f in feet], dtype=np.float32)
    if [h.name for h in old] == [b[0] for b in boxes] + [f"{prefix}/footprints"] and old[-1].points.shape == pts.shape:
        for h, (_, dims, pos, wxyz) in zip(old, boxes):
            h.dimensions, h.position, h.wxyz = dims, pos, wxyz
        old[-1].points = pts
        return old
    for h in old:
        h.remove()
    darker = tuple(round(ROUGH_SHADE * c) for c in shade)
    new = [scene.add_box(name, dimensions=dims, color=darker if k % 2 else shade, position=pos, wxyz=wxyz,
                         cast_shadow=False, receive_shadow=False) for k, (name, dims, pos, wxyz) in enumerate(boxes)]
    new.append(scene.add_point_cloud(f"{prefix}/footprints", points=pts, colors=(200, 40, 40), point_size=0.04,
                                     point_shape="circle"))
    return new


def view_basis(look_at: Array, position: Array) -> tuple[Array, Array, Array]:
    """The unit vectors ``(forward, right, up)`` of a camera at ``position`` looking at ``look_at``, the scene's
    ``z`` up (as the page's camera)."""
    fwd = np.asarray(look_at, dtype=float) - np.asarray(position, dtype=float)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return fwd, right, np.cross(right, fwd)


def project(points: Array, look_at: Array, position: Array, fov: float, aspect: float) -> Array:
    """Where scene ``points`` (rows) show in the view of a camera at ``position`` looking at ``look_at``, vertical
    field ``fov`` (radians), width over height ``aspect``: rows ``(x, y)`` from -1 (left, bottom edge) to 1 (right,
    top edge); a point behind the camera gets ``inf``."""
    fwd, right, up = view_basis(look_at, position)
    d = np.atleast_2d(np.asarray(points, dtype=float)) - np.asarray(position, dtype=float)
    depth = d @ fwd
    t = math.tan(0.5 * fov)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.stack([(d @ right) / (depth * t * aspect), (d @ up) / (depth * t)], axis=1)
    out[depth <= 0] = np.inf
    return out


def frame_points(top: float, lanes: Sequence[float], span: tuple[float, float] | None = None,
                 arrows: tuple[float, float] | None = None) -> Array:
    """The scene points a framed view keeps inside it (rows): in each lane at scene ``y`` in ``lanes``, the box of
    bipeds standing ``top`` m over their ground at ``z = 0``, from ``span[0]`` to ``span[1]`` m along the walk about
    the hip at ``x = 0`` (default :data:`FRAME_REACH` of ``top`` each way), with :data:`FRAME_MARGIN` of ``top``
    around; with ``arrows = (hip height, length)`` also the circle the Y, Yp arrows' heads sweep about the first
    lane's hip (they turn with the configuration), with half that margin."""
    m = FRAME_MARGIN * top
    lo, hi = span if span is not None else (-FRAME_REACH * top, FRAME_REACH * top)
    pts = [(x, y, z) for y in lanes for x in (lo - m, hi + m) for z in (-m, top + m)]
    if arrows is not None:
        hip, length = arrows
        r = length + 0.5 * m
        pts += [(r * math.cos(a), float(lanes[0]) + ARROW_FRONT, hip + r * math.sin(a))
                for a in np.linspace(0.0, 2 * math.pi, 24, endpoint=False)]
    return np.array(pts, dtype=float)


def camera_view(top: float, lanes: Sequence[float], fov: float = DEFAULT_FOV, aspect: float = 1.0, *,
                span: tuple[float, float] | None = None,
                arrows: tuple[float, float] | None = None) -> tuple[Array, Array]:
    """``(look_at, position)`` of a camera that shows, from the side (from the direction of :data:`CAMERA_OFFSET`),
    the points of :func:`frame_points` (bipeds whose highest point stands ``top`` m over their ground in the lanes at
    scene ``y`` in ``lanes``, their ``span`` along the walk and the Y, Yp ``arrows``) in a view of vertical field
    ``fov`` (radians) and width over height ``aspect``: it looks at their middle (midway between the lanes) and
    stands as near as keeps them all inside the view. The width binds in a narrow view (the 3D view between the
    docked panels of a projector's 1366 x 768 page is about 0.57 as wide as tall), the height in a wide one."""
    fov = fov if math.isfinite(fov) and 0.1 < fov < 3.0 else DEFAULT_FOV
    aspect = aspect if math.isfinite(aspect) and aspect > 0.1 else 1.0
    pts = frame_points(top, lanes, span, arrows)
    u = CAMERA_OFFSET / np.linalg.norm(CAMERA_OFFSET)  # the camera looks along -u, toward +y
    look_at = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    look_at[1] = 0.5 * (min(lanes) + max(lanes))
    tx, ty = math.tan(0.5 * fov) * aspect, math.tan(0.5 * fov)

    def distance(at: Array) -> float:  # the nearest camera on the line at + d u that has every point inside
        _, right, up = view_basis(at, at + u)
        r = pts - at
        return float(np.max(np.maximum(np.abs(r @ right) / tx, np.abs(r @ up) / ty) + r @ u))

    for _ in range(4):  # centre the points in the view (the camera looks a little down on them)
        d = distance(look_at)
        xy = project(pts, look_at, look_at + d * u, fov, aspect)
        _, right, up = view_basis(look_at, look_at + u)
        mid = 0.5 * (xy.min(axis=0) + xy.max(axis=0))
        look_at = look_at + d * (mid[0] * tx * right + mid[1] * ty * up)
        look_at[1] = 0.5 * (min(lanes) + max(lanes))
    return look_at, look_at + distance(look_at) * u


def two_link_height(leg_length: float) -> float:
    """How tall the two-link biped stands (m): its leg and the hip ball on top."""
    return (1.0 + HIP_RADIUS) * leg_length


def two_link_span(views: Sequence[ShownWalk]) -> tuple[float, float]:
    """How far behind and ahead of the hip the two-link bipeds' feet reach along their walks (m; the scene keeps
    the hip where the camera looks). The default reach of :func:`frame_points`, half the biped's height each way,
    left a 1366 x 768 page's narrow 3D view framing about 1.4 m for a gait whose feet span 0.5 m."""
    lo, hi = [0.0], [0.0]
    for view in views:
        tr = view.trajectory
        dx = np.concatenate([tr.stance_foot[:, 0], tr.swing_foot[:, 0]]) - np.tile(tr.hip[:, 0], 2)
        lo.append(float(dx.min()))
        hi.append(float(dx.max()))
    return min(lo), max(hi)


def camera_shape(camera: Any) -> tuple[float, float]:
    """``(fov, aspect)`` the page reported for ``camera`` (a viser client's; the defaults until it has)."""
    return (float(getattr(camera, "fov", DEFAULT_FOV) or DEFAULT_FOV),
            float(getattr(camera, "aspect", 1.0) or 1.0))


def two_link_arrows(leg_length: float) -> tuple[float, float]:
    """The two-link's Y, Yp arrows for :func:`frame_points`: ``(hip height, drawn length)`` (m)."""
    return leg_length, ARROW_LENGTH * leg_length


def aim_camera(camera: Any, top: float, lanes: Sequence[float], *, span: tuple[float, float] | None = None,
               arrows: tuple[float, float] | None = None) -> None:
    """Set ``camera`` (a viser client's) to :func:`camera_view` with the field of view and shape the page reported
    (:func:`camera_shape`)."""
    look_at, position = camera_view(top, lanes, *camera_shape(camera), span=span, arrows=arrows)
    camera.position = position  # first: viser moves the look-at point along with a new position
    camera.look_at = look_at


class BipedScene:
    """The scene nodes of one client; :meth:`show` poses the bipeds at one sample each."""

    def __init__(self, scene: Any) -> None:
        self.scene = scene
        self._nodes: list[dict[str, Any]] = []  # per lane: the biped's nodes
        self._legs: list[float] = []  # per lane: the leg length its nodes were made for
        self._ground: list[list[Any]] = []  # per lane: the ground's boxes, then its footprints
        self._fallen: list[bool] = []  # per lane: drawn in the fallen colour
        self._arrows: dict[str, Any] = {}  # the Y, Yp arrows and their labels, made when first shown
        self.world = scene.add_frame("/world", show_axes=False)  # moved by follow()
        scene.set_up_direction("+z")
        scene.configure_default_lights(enabled=False, cast_shadow=False)
        scene.configure_environment_map(None)
        scene.add_light_ambient("/light/ambient", intensity=0.8)
        scene.add_light_directional("/light/sun", intensity=1.5, position=(2.0, -3.0, 5.0))

    def _remove_lane(self, i: int) -> None:
        for h in [*self._nodes[i].values(), *self._ground[i]]:
            h.remove()

    def build(self, views: list[ShownWalk]) -> None:
        """Show these walks, one lane each: a lane's biped is recreated only when its leg length
        changes, its ground moved and resized where it can be; lanes no longer needed are removed."""
        while len(self._nodes) > len(views):
            self._remove_lane(len(self._nodes) - 1)
            self._nodes.pop(), self._legs.pop(), self._ground.pop(), self._fallen.pop()
        for i, view in enumerate(views):
            if i == len(self._nodes):
                self._nodes.append({})
                self._legs.append(float("nan"))
                self._ground.append([])
                self._fallen.append(False)
            if self._legs[i] != view.leg_length:
                for h in self._nodes[i].values():
                    h.remove()
                self._nodes[i] = self._biped(i, view.leg_length)
                self._legs[i] = view.leg_length
                self._fallen[i] = False
            self._ground[i] = self._place_ground(self._ground[i], view, i)

    def _biped(self, i: int, L: float) -> dict[str, Any]:
        plain = {"cast_shadow": False, "receive_shadow": False}
        leg, dark = 0.02 * L, (30, 30, 30)
        add_leg, add_ball = self.scene.add_cylinder, self.scene.add_icosphere
        return {
            "stance": add_leg(f"/world/biped{i}/stance", radius=leg, height=L, color=LEG_COLORS[i % 2], **plain),
            "swing": add_leg(f"/world/biped{i}/swing", radius=leg, height=L, color=SWING_COLORS[i % 2], **plain),
            "hip": add_ball(f"/world/biped{i}/hip", radius=HIP_RADIUS * L, color=(60, 60, 60), **plain),
            "foot_a": add_ball(f"/world/biped{i}/foot_a", radius=0.03 * L, color=dark, **plain),
            "foot_b": add_ball(f"/world/biped{i}/foot_b", radius=0.03 * L, color=dark, **plain),
        }

    def _place_ground(self, old: list[Any], view: ShownWalk, i: int) -> list[Any]:
        """Lane ``i``'s ground and footprints (see :func:`place_ground`)."""
        x_end = float(max(view.trajectory.hip[:, 0].max(), view.footholds[:, 0].max())) + 1.0
        return place_ground(self.scene, old, view.footholds, x_end, i * LANE, f"/world/ground{i}",
                            GROUND_SHADES[i % 2])

    def show(self, views: list[ShownWalk], samples: list[int]) -> None:
        """Pose biped ``i`` at sample ``samples[i]`` of ``views[i]``."""
        for i, (view, k) in enumerate(zip(views, samples)):
            if i >= len(self._nodes):
                break
            nodes, lane, tr = self._nodes[i], i * LANE, view.trajectory
            foot, hip = to_scene(tr.stance_foot[k], lane), to_scene(tr.hip[k], lane)
            swing = to_scene(tr.swing_foot[k], lane)
            pos, rot = leg_pose(foot, hip)
            nodes["stance"].position, nodes["stance"].wxyz = pos, rot
            pos, rot = leg_pose(swing, hip)
            nodes["swing"].position, nodes["swing"].wxyz = pos, rot
            nodes["hip"].position = hip
            nodes["foot_a"].position = foot
            nodes["foot_b"].position = swing
            fallen = bool(view.fell and k == len(tr.t) - 1)
            if fallen != self._fallen[i]:  # the walk's last sample, where it fell: the legs turn red
                nodes["stance"].color = FALLEN_COLOR if fallen else LEG_COLORS[i % 2]
                nodes["swing"].color = FALLEN_COLOR if fallen else SWING_COLORS[i % 2]
                self._fallen[i] = fallen

    def show_frame(self, view: ShownWalk, k: int, Y: Array, Yp: Array) -> None:
        """Draw ``Y`` and ``Yp`` (the frame at sample ``k`` of the first walk) as arrows at its hip."""
        hip = to_scene(view.trajectory.hip[k])
        pts = frame_arrows(hip, Y, Yp, ARROW_LENGTH * view.leg_length)
        if not self._arrows:
            colors = np.array(ARROW_COLORS, dtype=np.uint8)
            self._arrows["arrows"] = self.scene.add_arrows("/world/frame/arrows", points=pts.astype(np.float32),
                                                           colors=colors, shaft_radius=0.012, head_radius=0.03,
                                                           head_length=0.06)
            for i, name in enumerate(("Y", "Yp")):
                self._arrows[name] = self.scene.add_label(f"/world/frame/{name}", name, position=pts[i, 1],
                                                          anchor="bottom-center")
        else:
            self._arrows["arrows"].points = pts.astype(np.float32)
            for i, name in enumerate(("Y", "Yp")):
                self._arrows[name].position = pts[i, 1]
        for h in self._arrows.values():
            if not h.visible:
                h.visible = True

    def hide_frame(self) -> None:
        for h in self._arrows.values():
            if h.visible:
                h.visible = False

    @property
    def frame_shown(self) -> bool:
        """Whether the Y, Yp arrows are on show."""
        return bool(self._arrows) and bool(self._arrows["arrows"].visible)

    @property
    def lanes(self) -> int:
        return len(self._nodes)

    def fallen(self, lane: int = 0) -> bool:
        """Whether the biped of ``lane`` is drawn fallen (red)."""
        return lane < len(self._fallen) and self._fallen[lane]

    def aim(self, camera: Any, lanes: int, leg_length: float = 1.0, span: tuple[float, float] | None = None) -> None:
        """Point the client's camera at the bipeds from the side (at the start, and when a lane is added or
        removed or the view's shape changed): :func:`aim_camera` for bipeds as tall as the leg in these lanes, as
        far along the walk as their feet reach (``span``, :func:`two_link_span`), with room for the Y, Yp arrows
        at the hip; the user may orbit and zoom from there."""
        aim_camera(camera, two_link_height(leg_length), [i * LANE for i in range(max(lanes, 1))], span=span,
                   arrows=two_link_arrows(leg_length))

    def follow(self, views: list[ShownWalk], samples: list[int]) -> None:
        """Keep the first biped in view: the world (bipeds and ground, under the frame ``/world``) slides
        back under the camera as the biped walks forward and down, so that its hip stays where the camera
        looks; the camera itself is the user's (orbit and zoom work while it follows)."""
        if not views:
            return
        hip = views[0].trajectory.hip[samples[0]]
        self.world.position = (-float(hip[0]), 0.0, -(float(hip[1]) - views[0].leg_length))
