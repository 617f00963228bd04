"""The top-down view of the maze in viser's 3D scene: obstacles, start, goal, checkpoints, vehicle, lidar.

:class:`MazeScene` draws with viser scene primitives only (extruded obstacle meshes, flat discs, line
segments). :meth:`MazeScene.draw_map` (re)builds the static part after every reset that changed the map;
:meth:`MazeScene.update` moves the vehicle, redraws the lidar rays and dims passed checkpoints, once per
simulation step. The camera looks straight down at the arena (:func:`top_down_camera`).

Only the recorder's loop thread calls these methods (viser queues the messages thread-safely).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import numpy.typing as npt
import viser

from demo_rl.geometry import triangulate

OBSTACLE_HEIGHT = 1.2  # m, extrusion of the obstacles and the arena walls
WALL_THICKNESS = 1.0  # m, drawn outside the arena like the physics' border walls
CAR_HEIGHT = 0.8  # m
DRONE_HEIGHT = 0.4  # m
CHECKPOINT_DISC_RADIUS = 0.6  # m (the pass radius itself is larger; the disc marks the point)
CAMERA_FOV = math.radians(45.0)  # vertical field of view of the top-down camera
CAMERA_MARGIN = 1.06  # the arena fills 1 / margin of the view along its tighter axis
DEFAULT_ASPECT = 16 / 10  # viewport width / height assumed before a client reports its own

FLOOR = (236, 236, 228)
OBSTACLE = (72, 74, 86)
UNEXPECTED = (214, 128, 44)
CHECKPOINT = (226, 82, 184)
CHECKPOINT_DONE = (186, 168, 180)
PATH = (236, 150, 210)
GOAL = (46, 170, 84)
START = (90, 140, 230)
VEHICLE = (30, 90, 200)
VEHICLE_NOSE = (250, 250, 250)
RAY = (250, 170, 40)


def _quat_z(angle: float) -> tuple[float, float, float, float]:
    """``wxyz`` quaternion of a rotation by ``angle`` (rad) about +z."""
    return (math.cos(angle / 2.0), 0.0, 0.0, math.sin(angle / 2.0))


def extrude(
    polygons: list[npt.NDArray[np.float64]] | tuple[npt.NDArray[np.float64], ...], height: float
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint32]]:
    """One triangle mesh of simple polygons extruded from ``z = 0`` to ``z = height``.

    Args:
        polygons: ``(k, 2)`` vertex arrays (convex or concave, any orientation).
        height: Extrusion height (m).

    Returns:
        ``(vertices (V, 3) float32, faces (F, 3) uint32)``: top faces and outward side walls, no bottoms.
    """
    verts: list[npt.NDArray[np.float64]] = []
    faces: list[npt.NDArray[np.int64]] = []
    n = 0
    for poly in polygons:
        for tri in triangulate(np.asarray(poly, dtype=np.float64)):
            verts.append(np.column_stack([tri, np.full(3, height)]))
            faces.append(np.array([[n, n + 1, n + 2]]))
            n += 3
        p = np.asarray(poly, dtype=np.float64)
        area2 = float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))
        if area2 < 0:
            p = p[::-1]
        a, b = p, np.roll(p, -1, axis=0)
        k = len(p)
        z0, z1 = np.zeros((k, 1)), np.full((k, 1), height)
        quad = np.stack([np.hstack([a, z0]), np.hstack([b, z0]), np.hstack([b, z1]), np.hstack([a, z1])], 1)
        verts.append(quad.reshape(-1, 3))
        base = n + 4 * np.arange(k)[:, None]
        faces.append(np.concatenate([base + np.array([0, 1, 2]), base + np.array([0, 2, 3])]))
        n += 4 * k
    if not verts:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
    return np.concatenate(verts).astype(np.float32), np.concatenate(faces).astype(np.uint32)


def disc(radius: float, segments: int = 32) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint32]]:
    """A flat disc in the ``z = 0`` plane facing +z.

    Args:
        radius: Disc radius (m).
        segments: Number of rim vertices.

    Returns:
        ``(vertices, faces)`` of a triangle fan.
    """
    t = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
    rim = np.column_stack([radius * np.cos(t), radius * np.sin(t), np.zeros(segments)])
    verts = np.vstack([np.zeros((1, 3)), rim]).astype(np.float32)
    i = np.arange(segments)
    faces = np.column_stack([np.zeros(segments, np.int64), 1 + i, 1 + (i + 1) % segments]).astype(np.uint32)
    return verts, faces


def border_walls(width: float, height: float) -> list[npt.NDArray[np.float64]]:
    """The four arena walls as rectangles just outside ``[0, width] × [0, height]``."""
    t = WALL_THICKNESS
    return [
        np.array([[-t, -t], [width + t, -t], [width + t, 0.0], [-t, 0.0]]),
        np.array([[-t, height], [width + t, height], [width + t, height + t], [-t, height + t]]),
        np.array([[-t, 0.0], [0.0, 0.0], [0.0, height], [-t, height]]),
        np.array([[width, 0.0], [width + t, 0.0], [width + t, height], [width, height]]),
    ]


@dataclasses.dataclass(frozen=True)
class CameraPose:
    """A camera pose in world coordinates (z up)."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float]
    fov: float


def top_down_camera(width: float, height: float, aspect: float = DEFAULT_ASPECT) -> CameraPose:
    """A camera straight above the arena's centre, looking down, whose view just holds the arena.

    Screen-up is world +y and screen-right world +x, so the view matches the map's own axes.

    Args:
        width: Arena width (m, along x).
        height: Arena height (m, along y).
        aspect: Viewport width / height.

    Returns:
        The pose, with the vertical field of view :data:`CAMERA_FOV`.
    """
    half = math.tan(CAMERA_FOV / 2.0)
    aspect = aspect if math.isfinite(aspect) and aspect > 0 else DEFAULT_ASPECT
    span_h = height + 2 * WALL_THICKNESS
    span_w = width + 2 * WALL_THICKNESS
    dist = CAMERA_MARGIN * max(span_h / (2 * half), span_w / (2 * half * aspect)) + OBSTACLE_HEIGHT
    cx, cy = width / 2.0, height / 2.0
    return CameraPose(position=(cx, cy, dist), look_at=(cx, cy, 0.0), up=(0.0, 1.0, 0.0), fov=CAMERA_FOV)


def client_aspect(client: viser.ClientHandle) -> float | None:
    """The viewport aspect ratio a client reported, or ``None`` before its first camera message."""
    cam = client.camera
    if cam.update_timestamp == 0.0:
        return None
    w, h = cam.image_width, cam.image_height
    return w / h if w > 0 and h > 0 else None


def apply_camera(client: viser.ClientHandle, pose: CameraPose) -> None:
    """Point one client's camera (its later mouse orbiting is left alone).

    Args:
        client: The viser client.
        pose: Where to look from.
    """
    with client.atomic():
        client.camera.fov = pose.fov
        client.camera.up_direction = pose.up
        # The position setter drags look_at along by the same offset, so set look_at last.
        client.camera.position = pose.position
        client.camera.look_at = pose.look_at


def set_initial_camera(server: viser.ViserServer, pose: CameraPose) -> None:
    """Set the pose new clients start with and "Reset View" returns to."""
    cam = server.initial_camera
    cam.fov = pose.fov
    cam.up = pose.up
    cam.look_at = pose.look_at
    cam.position = pose.position


class MazeScene:
    """The maze, the checkpoints and the vehicle of one env in a viser scene."""

    def __init__(self, server: viser.ViserServer, *, show_lidar: bool = True) -> None:
        """Create an empty scene.

        Args:
            server: The viser server whose (shared) scene is drawn into.
            show_lidar: Draw the lidar rays.
        """
        self._server = server
        self._scene = server.scene
        self._map_nodes: list[Any] = []
        self._checkpoints: Any = None
        self._n_checkpoints = 0
        self._passed = -1
        self._vehicle: Any = None
        self._rays: Any = None
        self._show_lidar = show_lidar
        self._arena = (1.0, 1.0)
        self._scene.set_up_direction("+z")
        # No image-based lighting: it washes the flat top-down colours out; the default lights remain.
        self._scene.configure_environment_map(None)

    @property
    def arena_size(self) -> tuple[float, float]:
        """``(width, height)`` of the map drawn last (m)."""
        return self._arena

    @property
    def show_lidar(self) -> bool:
        """Whether the lidar rays are drawn."""
        return self._show_lidar

    @show_lidar.setter
    def show_lidar(self, value: bool) -> None:
        self._show_lidar = bool(value)
        if self._rays is not None:
            self._rays.visible = self._show_lidar

    def draw_map(self, env: Any) -> None:
        """Replace the static scene with the map, checkpoints and vehicle of ``env`` (after a reset).

        Args:
            env: The unwrapped maze env (``CarMazeEnv`` or ``DroneMazeEnv``).
        """
        m = env.maze_map
        assert m is not None, "draw_map needs a reset env"
        for node in self._map_nodes:
            node.remove()
        self._map_nodes = []
        w, h = float(m.size[0]), float(m.size[1])
        self._arena = (w, h)
        self._draw_arena(env, w, h)
        self._draw_start_and_goal(m)
        self._draw_checkpoints(env, m)
        self._passed = -1
        self._draw_vehicle(env)
        self.update(env)

    def _draw_arena(self, env: Any, w: float, h: float) -> None:
        """The floor, its grid, the border walls, the obstacles and any unexpected ones."""
        m = env.maze_map
        sc = self._scene
        nodes = self._map_nodes
        floor_v = np.array([[0, 0, 0], [w, 0, 0], [w, h, 0], [0, h, 0]], np.float32)
        floor_f = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
        nodes.append(
            sc.add_mesh_simple("/maze/floor", floor_v, floor_f, color=FLOOR, receive_shadow=False, cast_shadow=False)
        )
        step = 10.0 if max(w, h) > 30 else 5.0
        nodes.append(
            sc.add_grid(
                "/maze/grid",
                width=w,
                height=h,
                cell_size=step,
                section_size=step * 5,
                cell_color=(210, 210, 200),
                section_color=(190, 190, 180),
                position=(w / 2, h / 2, 0.005),
                shadow_opacity=0.0,
                fade_distance=1e4,
            )
        )
        verts, faces = extrude([*border_walls(w, h), *m.obstacles], OBSTACLE_HEIGHT)
        nodes.append(
            sc.add_mesh_simple(
                "/maze/obstacles",
                verts,
                faces,
                color=OBSTACLE,
                flat_shading=True,
                side="double",
                cast_shadow=False,
            )
        )
        if len(env.unexpected):
            verts, faces = extrude(list(env.unexpected), OBSTACLE_HEIGHT)
            nodes.append(
                sc.add_mesh_simple(
                    "/maze/unexpected",
                    verts,
                    faces,
                    color=UNEXPECTED,
                    flat_shading=True,
                    side="double",
                    cast_shadow=False,
                )
            )

    def _draw_start_and_goal(self, m: Any) -> None:
        """The goal disc with its label and the start arrow."""
        sc = self._scene
        nodes = self._map_nodes
        gv, gf = disc(float(m.goal_radius), 48)
        nodes.append(
            sc.add_mesh_simple(
                "/maze/goal",
                gv,
                gf,
                color=GOAL,
                opacity=0.55,
                position=(float(m.goal[0]), float(m.goal[1]), 0.02),
                cast_shadow=False,
            )
        )
        nodes.append(sc.add_label("/maze/goal_label", "goal", position=(m.goal[0], m.goal[1], 0.3)))
        sv = np.array([[1.6, 0, 0], [-1.0, 1.1, 0], [-1.0, -1.1, 0]], np.float32)
        nodes.append(
            sc.add_mesh_simple(
                "/maze/start",
                sv,
                np.array([[0, 1, 2]], np.uint32),
                color=START,
                opacity=0.6,
                position=(m.start.x, m.start.y, 0.02),
                wxyz=_quat_z(m.start.heading),
                cast_shadow=False,
            )
        )

    def _draw_checkpoints(self, env: Any, m: Any) -> None:
        """The planned path from the start and its checkpoint discs (recoloured as they are passed)."""
        sc = self._scene
        nodes = self._map_nodes
        cps = np.asarray(env.checkpoints, dtype=np.float64).reshape(-1, 2)
        self._n_checkpoints = len(cps)
        path = np.vstack([[m.start.x, m.start.y], cps])
        if len(path) >= 2:
            seg = np.stack([path[:-1], path[1:]], axis=1)
            pts = np.concatenate([seg, np.full((len(seg), 2, 1), 0.03)], axis=2)
            nodes.append(sc.add_line_segments("/maze/path", pts, PATH, thickness=0.15))
        if len(cps):
            dv, df = disc(CHECKPOINT_DISC_RADIUS, 20)
            positions = np.column_stack([cps, np.full(len(cps), 0.04)])
            self._checkpoints = sc.add_batched_meshes_simple(
                "/maze/checkpoints",
                dv,
                df,
                batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (len(cps), 1)),
                batched_positions=positions,
                batched_colors=np.tile(CHECKPOINT, (len(cps), 1)).astype(np.uint8),
                cast_shadow=False,
                receive_shadow=False,
                lod="off",
            )
            nodes.append(self._checkpoints)
        else:
            self._checkpoints = None

    def _draw_vehicle(self, env: Any) -> None:
        sc = self._scene
        if self._vehicle is not None:
            self._vehicle.remove()
        self._vehicle = sc.add_frame("/vehicle", show_axes=False)
        shape = env.dynamics.shape
        if hasattr(shape, "get_vertices"):
            local = np.array([(v.x, v.y) for v in shape.get_vertices()], dtype=np.float64)
            verts, faces = extrude([local], CAR_HEIGHT)
            sc.add_mesh_simple("/vehicle/body", verts, faces, color=VEHICLE, flat_shading=True, cast_shadow=False)
            front = float(local[:, 0].max())
            half_w = float(local[:, 1].max())
            nose = np.array(
                [
                    [front - 0.1, 0, CAR_HEIGHT + 0.02],
                    [front - 1.3, 0.7 * half_w, CAR_HEIGHT + 0.02],
                    [front - 1.3, -0.7 * half_w, CAR_HEIGHT + 0.02],
                ],
                np.float32,
            )
            sc.add_mesh_simple(
                "/vehicle/nose", nose, np.array([[0, 1, 2]], np.uint32), color=VEHICLE_NOSE, side="double"
            )
        else:
            r = float(shape.radius)
            sc.add_cylinder(
                "/vehicle/body",
                radius=r,
                height=DRONE_HEIGHT,
                color=VEHICLE,
                position=(0.0, 0.0, DRONE_HEIGHT / 2),
                wxyz=(1.0, 0.0, 0.0, 0.0),
            )
            rv, rf = disc(max(2.0, 3.0 * r), 32)  # the disc alone is a few pixels wide on a large map
            sc.add_mesh_simple("/vehicle/halo", rv, rf, color=VEHICLE, opacity=0.35, position=(0, 0, 0.05))
        n = len(env.ray_angles)
        # The rays are children of the vehicle (its frame), so they move with it even if a slow client
        # re-renders the segments' lengths a little later than it moves the vehicle.
        self._rays = sc.add_line_segments(
            "/vehicle/lidar", np.zeros((n, 2, 3), np.float32), RAY, thickness=0.08, visible=self._show_lidar
        )

    def update(self, env: Any) -> None:
        """Move the vehicle, redraw the lidar rays and dim passed checkpoints (once per step).

        Args:
            env: The unwrapped maze env.
        """
        body = env.world_body
        x, y = float(body.position[0]), float(body.position[1])
        with self._server.atomic():
            if self._vehicle is not None:
                self._vehicle.position = (x, y, 0.0)
                self._vehicle.wxyz = _quat_z(float(body.angle))
            if self._rays is not None and self._show_lidar:
                dist = env.lidar_distances()
                ang = env._ray_heading() - float(body.angle) + np.asarray(env.ray_angles)  # vehicle frame
                pts = np.zeros((len(ang), 2, 3), np.float32)
                pts[:, 1, 0] = dist * np.cos(ang)
                pts[:, 1, 1] = dist * np.sin(ang)
                pts[:, :, 2] = 0.5
                self._rays.points = pts
            passed = int(env._next_cp)
            if self._checkpoints is not None and passed != self._passed:
                colors = np.tile(np.array(CHECKPOINT, np.uint8), (self._n_checkpoints, 1))
                colors[: min(passed, self._n_checkpoints)] = CHECKPOINT_DONE
                self._checkpoints.batched_colors = colors
                self._passed = passed
