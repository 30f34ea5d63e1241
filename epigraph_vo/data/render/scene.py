"""The street around the road: building blocks with window grids, parked cars and poles.

Everything is placed in road coordinates (arc length ``s``, signed lateral offset ``d``, positive
to the left) and stored in the scene frame (z up, metres). Buildings are straight boxes, so on
curves they are chords of the street, as real blocks are.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epigraph_vo.data.render.textures import NoiseTexture
from epigraph_vo.data.render.trajectory import Centreline

ROAD_HALF_WIDTH = 5.5  # m from the centreline to the curb
PARKING_WIDTH = 2.2  # m, the parking lane along each curb
SIDEWALK_WIDTH = 2.5  # m between the curb and the facades
MAX_SAGITTA = 0.5  # m a straight facade may bulge from the curved street line

# Indices into StreetScene.textures, and the texel size (m) of each noise tile
ASPHALT, ASPHALT_COARSE, PLASTER, PAVING, METAL = range(5)
TEXELS = (0.02, 0.11, 0.02, 0.02, 0.015)
BETAS = (0.55, 1.0, 0.75, 0.7, 0.9)


@dataclass(frozen=True)
class WindowGrid:
    """A facade's windows: centres every ``spacing`` m along the wall and ``floor`` m up."""

    spacing: float
    floor: float
    width: float
    height: float
    sill: float  # m from the floor to the bottom of the window
    ground: float  # m above the street below which there are no windows (shop fronts, doors)
    glass: float  # albedo of the glass


@dataclass(frozen=True)
class Material:
    """Albedo modulated by a noise texture: ``albedo * (1 + contrast * noise)``."""

    albedo: float
    contrast: float
    texture: int
    offset: tuple[float, float] = (0.0, 0.0)  # m, so neighbouring walls do not share texture
    windows: WindowGrid | None = None


@dataclass(frozen=True)
class Box:
    """A box turned by ``yaw`` about z: local x along the street. center ``[3]``, half ``[3]`` in m."""

    center: np.ndarray
    yaw: float
    half: np.ndarray
    material: Material


@dataclass(frozen=True)
class Pole:
    """A vertical cylinder standing on the ground at ``xy`` (m)."""

    xy: np.ndarray
    radius: float
    height: float
    material: Material


@dataclass(frozen=True)
class StreetScene:
    road: Centreline
    boxes: tuple[Box, ...]
    poles: tuple[Pole, ...]
    textures: tuple[NoiseTexture, ...]


def _frame_at(road: Centreline, s: float):
    xy, heading, _ = road.at(s)
    normal = np.array([-np.sin(heading[0]), np.cos(heading[0])])
    return xy[0], float(heading[0]), normal


def _max_curvature(road: Centreline, s0: float, s1: float) -> float:
    sel = (road.s >= s0) & (road.s <= s1)
    return float(np.max(np.abs(road.curvature[sel]), initial=0.0))


def _facade_material(rng: np.random.Generator) -> Material:
    spacing = rng.uniform(2.3, 3.6)
    windows = WindowGrid(spacing=spacing, floor=rng.uniform(2.9, 3.5),
                         width=rng.uniform(0.9, min(1.6, spacing - 0.7)), height=rng.uniform(1.3, 1.8),
                         sill=rng.uniform(0.7, 1.0), ground=rng.choice([0.0, rng.uniform(3.0, 4.0)]),
                         glass=rng.uniform(0.06, 0.22))
    return Material(albedo=rng.uniform(0.35, 0.75), contrast=rng.uniform(0.25, 0.4), texture=PLASTER,
                    offset=tuple(rng.uniform(0, 50, 2)), windows=windows)


def _buildings(road: Centreline, side: int, s_end: float, rng: np.random.Generator) -> list[Box]:
    boxes, s = [], -20.0
    while s < s_end:
        width = rng.uniform(8.0, 24.0)
        kappa = _max_curvature(road, s, s + width)
        if kappa > 0:  # keep the chord within MAX_SAGITTA of the curved street line
            width = max(4.0, min(width, np.sqrt(8.0 * MAX_SAGITTA / kappa)))
        depth = min(rng.uniform(8.0, 14.0), 0.5 / kappa) if kappa > 0 else rng.uniform(8.0, 14.0)
        setback = ROAD_HALF_WIDTH + SIDEWALK_WIDTH + rng.uniform(0.0, 1.0)
        xy, heading, normal = _frame_at(road, s + 0.5 * width)
        height = rng.uniform(7.0, 22.0)
        centre = xy + normal * side * (setback + 0.5 * depth)
        boxes.append(Box(center=np.array([centre[0], centre[1], 0.5 * height]), yaw=heading,
                         half=np.array([0.5 * width, 0.5 * depth, 0.5 * height]),
                         material=_facade_material(rng)))
        gap = rng.uniform(0.3, 2.0) if rng.random() < 0.8 else rng.uniform(6.0, 14.0)
        s += width + gap
    return boxes


def _car(xy: np.ndarray, yaw: float, rng: np.random.Generator) -> list[Box]:
    """A parked car: a body box and a glazed cabin box."""
    body = Material(albedo=rng.uniform(0.1, 0.85), contrast=0.2, texture=METAL,
                    offset=tuple(rng.uniform(0, 20, 2)))
    glass = Material(albedo=0.12, contrast=0.5, texture=METAL, offset=tuple(rng.uniform(0, 20, 2)))
    forward = np.array([np.cos(yaw), np.sin(yaw)])
    cabin_xy = xy - 0.25 * forward
    return [Box(center=np.array([xy[0], xy[1], 0.72]), yaw=yaw, half=np.array([2.1, 0.88, 0.42]),
                material=body),
            Box(center=np.array([cabin_xy[0], cabin_xy[1], 1.39]), yaw=yaw,
                half=np.array([1.1, 0.78, 0.25]), material=glass)]


def _parked_cars(road: Centreline, side: int, s_end: float, rng: np.random.Generator) -> list[Box]:
    boxes, s = [], rng.uniform(0.0, 10.0)
    lateral = side * (ROAD_HALF_WIDTH - 0.5 * PARKING_WIDTH)
    while s < s_end:
        if rng.random() < 0.25:  # an empty stretch of curb
            s += rng.uniform(8.0, 30.0)
            continue
        xy, heading, normal = _frame_at(road, s)
        boxes += _car(xy + normal * lateral, heading + np.radians(rng.normal(0.0, 2.0)), rng)
        s += 4.2 + rng.uniform(0.8, 3.5)
    return boxes


def _poles(road: Centreline, side: int, s_end: float, rng: np.random.Generator) -> list[Pole]:
    poles, s = [], rng.uniform(0.0, 15.0)
    while s < s_end:
        xy, _, normal = _frame_at(road, s)
        material = Material(albedo=rng.uniform(0.3, 0.6), contrast=0.25, texture=METAL,
                            offset=tuple(rng.uniform(0, 20, 2)))
        poles.append(Pole(xy=xy + normal * side * (ROAD_HALF_WIDTH + 0.5), radius=rng.uniform(0.08, 0.15),
                          height=rng.uniform(4.5, 8.0), material=material))
        s += rng.uniform(14.0, 30.0)
    return poles


def _clear_of_road(box: Box, road: Centreline, margin: float) -> bool:
    """False when the box reaches into the road anywhere along it (a road that comes back)."""
    c, s = np.cos(box.yaw), np.sin(box.yaw)
    rel = road.xy - box.center[:2]
    local = np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]])
    inside = np.all(np.abs(local) < box.half[:2] + margin, axis=1)
    return not inside.any()


def layout_street(road: Centreline, s_end: float, seed: int) -> StreetScene:
    """Buildings, cars and poles along both sides of ``road`` up to arc length ``s_end``.

    Each kind and side draws from its own random stream, so a longer street starts exactly as
    a shorter one with the same seed.
    """
    textures = tuple(NoiseTexture(np.random.default_rng([seed, 3, k]), texel, beta)
                     for k, (texel, beta) in enumerate(zip(TEXELS, BETAS)))
    buildings, cars, poles = [], [], []
    for k, side in enumerate((1, -1)):
        buildings += _buildings(road, side, s_end, np.random.default_rng([seed, 4, k]))
        cars += _parked_cars(road, side, s_end, np.random.default_rng([seed, 5, k]))
        poles += _poles(road, side, s_end, np.random.default_rng([seed, 6, k]))
    buildings = [b for b in buildings if _clear_of_road(b, road, ROAD_HALF_WIDTH + 1.0)]
    cars = [b for b in cars if _clear_of_road(b, road, 2.3)]
    return StreetScene(road=road, boxes=tuple(buildings + cars), poles=tuple(poles), textures=textures)
