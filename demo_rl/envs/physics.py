"""Physics of the maze, apart from the task: a pymunk space built from a map, and the two vehicles.

Units are SI. The arena border and the obstacles are static pymunk shapes (concave obstacles are split into
convex pieces). Each vehicle owns a dynamic body and knows how to turn a normalised action into forces and
impulses for one physics sub-step. Crashes are counted as transitions from "touching nothing" to "touching
something", so scraping along a wall is one crash, not one per sub-step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pymunk
from pymunk._chipmunk import lib as _chipmunk

from demo_rl.envs.kernels import car_velocity_update
from demo_rl.geometry import FloatArray, convex_decompose
from demo_rl.maps.model import MazeMap
from demo_rl.vehicles import CarSpec, DroneSpec

GRAVITY = 9.81
"""m/s², for the tyre friction limit."""
VEHICLE_COLLISION_TYPE = 1
WALL_COLLISION_TYPE = 2
WALL_THICKNESS = 1.0
"""Thickness of the arena border wall segments (m), outside the arena."""
VEHICLE_CATEGORY = 0b10
WORLD_CATEGORY = 0b01
# The vehicles' per-sub-step state reads and writes go to Chipmunk's C functions directly (what pymunk's Body
# properties call, without building a Vec2d per read and without pymunk 7's attribute-setting hook): the same
# numbers, about half the cost of a car sub-step (24.5 µs -> 12.7 µs measured under load).


def arena_polygon(m: MazeMap) -> FloatArray:
    """The arena border as a CCW rectangle (its edges are the walls)."""
    w, h = m.size
    return np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])


@dataclass
class ContactCounter:
    """Counts begin/separate events of the vehicle with the world."""

    touching: int = 0
    crashes: int = 0

    def begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        if self.touching == 0:
            self.crashes += 1
        self.touching += 1

    def separate(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self.touching = max(0, self.touching - 1)


class World:
    """A pymunk space holding the static maze (arena walls + obstacles)."""

    def __init__(self, m: MazeMap, extra_obstacles: tuple[FloatArray, ...] = ()) -> None:
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.iterations = 10
        static = self.space.static_body
        w, h = m.size
        t = WALL_THICKNESS
        shapes: list[pymunk.Shape] = []
        for verts in (
            [(-t, -t), (w + t, -t), (w + t, 0.0), (-t, 0.0)],
            [(-t, h), (w + t, h), (w + t, h + t), (-t, h + t)],
            [(-t, 0.0), (0.0, 0.0), (0.0, h), (-t, h)],
            [(w, 0.0), (w + t, 0.0), (w + t, h), (w, h)],
        ):
            shapes.append(pymunk.Poly(static, verts))
        for poly in (*m.obstacles, *extra_obstacles):
            for piece in convex_decompose(poly):
                shapes.append(pymunk.Poly(static, piece.tolist()))
        world_filter = pymunk.ShapeFilter(categories=WORLD_CATEGORY)
        for s in shapes:  # what the shapes' property setters call, without pymunk's per-attribute hook
            _chipmunk.cpShapeSetCollisionType(s._shape, WALL_COLLISION_TYPE)
            _chipmunk.cpShapeSetFriction(s._shape, 0.4)
            _chipmunk.cpShapeSetElasticity(s._shape, 0.1)
            _chipmunk.cpShapeSetFilter(s._shape, world_filter)
        self.space.add(*shapes)
        self.contacts = ContactCounter()
        self.space.on_collision(
            VEHICLE_COLLISION_TYPE,
            WALL_COLLISION_TYPE,
            begin=self.contacts.begin,
            separate=self.contacts.separate,
        )

    def step(self, dt: float) -> None:
        """Advance the space by ``dt`` seconds."""
        self.space.step(dt)


def _make_body(
    space: pymunk.Space,
    mass: float,
    shape_fn: Callable[[pymunk.Body], pymunk.Shape],
    x: float,
    y: float,
    heading: float,
) -> tuple[pymunk.Body, pymunk.Shape]:
    body = pymunk.Body(mass, 1.0)
    shape = shape_fn(body)
    body.moment = shape.moment if math.isfinite(shape.moment) and shape.moment > 0 else 1.0
    shape.collision_type = VEHICLE_COLLISION_TYPE
    shape.friction = 0.4
    shape.elasticity = 0.1
    shape.filter = pymunk.ShapeFilter(categories=VEHICLE_CATEGORY, mask=WORLD_CATEGORY)
    body.position = (x, y)
    body.angle = heading
    space.add(body, shape)
    return body, shape


class CarDynamics:
    """A top-down car: rear-wheel drive, front-wheel steering, impulse-limited tyre grip so that it can drift.

    Per sub-step, for each axle the lateral velocity of the axle point is cancelled by an impulse at that point,
    capped at ``grip·m·g/2·dt``; past the cap the axle slides (drift). Drive and brake forces act along the body;
    quadratic drag and rolling resistance slow it down.
    """

    def __init__(self, world: World, spec: CarSpec, x: float, y: float, heading: float) -> None:
        self.spec = spec
        hl, hw = spec.length / 2.0, spec.width / 2.0

        def shape_fn(body: pymunk.Body) -> pymunk.Shape:
            s = pymunk.Poly(body, [(-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw)], radius=0.02)
            s.mass = spec.mass
            return s

        self.body, self.shape = _make_body(world.space, spec.mass, shape_fn, x, y, heading)
        self._params = np.array(
            [
                spec.wheelbase,
                spec.max_steer,
                spec.grip,
                spec.engine_force,
                spec.brake_force,
                spec.reverse_force,
                spec.max_reverse_speed,
                spec.drag_coefficient,
                spec.rolling_resistance,
                GRAVITY,
            ]
        )
        self.throttle = 0.0
        self.steer = 0.0

    def apply(self, action: Sequence[float], dt: float) -> None:
        """Apply the forces and tyre impulses of one sub-step for ``action = [throttle, steering]``."""
        cp = self.body._body
        pos = _chipmunk.cpBodyGetPosition(cp)
        vel = _chipmunk.cpBodyGetVelocity(cp)
        throttle, steer = float(action[0]), float(action[1])
        nvx, nvy, nw = car_velocity_update(
            pos.x,
            pos.y,
            _chipmunk.cpBodyGetAngle(cp),
            vel.x,
            vel.y,
            _chipmunk.cpBodyGetAngularVelocity(cp),
            throttle,
            steer,
            dt,
            self.spec.mass,
            _chipmunk.cpBodyGetMoment(cp),
            self._params,
        )
        _chipmunk.cpBodySetVelocity(cp, (nvx, nvy))
        _chipmunk.cpBodySetAngularVelocity(cp, nw)
        self.throttle, self.steer = throttle, steer


class DroneDynamics:
    """A disc that accelerates in the world's x and y directions with linear drag.

    The action vector (length clipped to 1) times the current maximum acceleration is the acceleration command.
    The maximum acceleration halves on every crash.
    """

    def __init__(self, world: World, spec: DroneSpec, x: float, y: float) -> None:
        self.spec = spec

        def shape_fn(body: pymunk.Body) -> pymunk.Shape:
            s = pymunk.Circle(body, spec.radius)
            s.mass = spec.mass
            return s

        self.body, self.shape = _make_body(world.space, spec.mass, shape_fn, x, y, 0.0)
        self.body.moment = float("inf")  # the drone never rotates, not even when it scrapes a wall
        self.max_accel = spec.max_accel
        self.accel = (0.0, 0.0)

    def apply(self, action: Sequence[float], dt: float) -> None:
        """Apply the acceleration of one sub-step for ``action = [accel_x, accel_y]``."""
        ax, ay = float(action[0]), float(action[1])
        norm = math.hypot(ax, ay)
        if norm > 1.0:
            ax, ay = ax / norm, ay / norm
        cp = self.body._body
        vel = _chipmunk.cpBodyGetVelocity(cp)
        vx, vy = vel.x, vel.y
        k, a = self.spec.drag, self.max_accel
        _chipmunk.cpBodySetVelocity(cp, (vx + (a * ax - k * vx) * dt, vy + (a * ay - k * vy) * dt))
        self.accel = (ax, ay)

    def on_crash(self) -> None:
        """Halve the maximum acceleration."""
        self.max_accel *= 0.5
