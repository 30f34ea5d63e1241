"""Ray casting of the street scene: one primary ray per pixel against analytic primitives.

Rays are ``K^-1 [u, v, 1]`` rotated into the scene frame, so the ray parameter of a hit is its depth
(camera z, metres). Boxes and poles are tested only inside the image rectangle their corners
project to, nearest first, against a depth buffer; the ground plane z = 0 fills the rest below
the horizon and an untextured sky the rest above it. Textures are filtered by the pixel
footprint (``depth / f / |cos(incidence)|`` metres) so distant surfaces blur instead of
shimmering, and a light Gaussian blur anti-aliases the silhouettes.
"""
from __future__ import annotations

import itertools

import numpy as np
from scipy.spatial import cKDTree

from epigraph_vo.data.render.scene import (ASPHALT, ASPHALT_COARSE, PARKING_WIDTH, PAVING,
                                           ROAD_HALF_WIDTH, SIDEWALK_WIDTH, Box, Material, Pole,
                                           StreetScene, WindowGrid)
from epigraph_vo.data.render.textures import band_coverage, pulse_coverage

NEAR = 0.1  # m, near clip for the image rectangles of primitives
FAR = 300.0  # m, nothing is drawn beyond
HAZE = 350.0  # m, distance at which contrast falls to 1/e
SKY_HORIZON, SKY_ZENITH = 0.82, 0.62  # untextured sky: brightness at the horizon and overhead
SUN = np.array([0.45, -0.35, 0.82]) / np.linalg.norm([0.45, -0.35, 0.82])  # scene frame
AMBIENT, DIFFUSE = 0.55, 0.5
ANTIALIAS_SIGMA = 0.5  # px

_SIGNS = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
_EDGES = np.array([(i, j) for i in range(8) for j in range(i + 1, 8)
                   if np.count_nonzero(_SIGNS[i] != _SIGNS[j]) == 1])


def _light(nx, ny, nz):
    return AMBIENT + DIFFUSE * np.clip(nx * SUN[0] + ny * SUN[1] + nz * SUN[2], 0.0, None)


class StreetRenderer:
    """Renders a :class:`StreetScene` from camera poses ``T_S_C`` into float images ``[H, W]``."""

    def __init__(self, scene: StreetScene, K: np.ndarray, width: int, height: int):
        self.scene, self.K, self.width, self.height = scene, np.asarray(K, float), width, height
        u, v = np.meshgrid(np.arange(width, dtype=np.float32), np.arange(height, dtype=np.float32))
        self._x = (u - self.K[0, 2]) / self.K[0, 0]
        self._y = (v - self.K[1, 2]) / self.K[1, 1]
        self._focal = float(self.K[0, 0])
        self._road_tree = cKDTree(scene.road.xy)
        self._box_corners = np.stack([self._corners(b.center, b.yaw, b.half) for b in scene.boxes]) \
            if scene.boxes else np.zeros((0, 8, 3))
        self._pole_corners = np.stack([self._corners(np.r_[p.xy, 0.5 * p.height], 0.0,
                                                     np.array([p.radius, p.radius, 0.5 * p.height]))
                                       for p in scene.poles]) if scene.poles else np.zeros((0, 8, 3))

    @staticmethod
    def _corners(center, yaw, half) -> np.ndarray:
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return (_SIGNS * half) @ R.T + center

    # -- the frame ---------------------------------------------------------------------------

    def render(self, T_S_C: np.ndarray) -> np.ndarray:
        """The image ``[H, W]`` float32 in about ``[0, 1]`` seen by the camera at pose ``T_S_C``."""
        import cv2

        R, o = np.asarray(T_S_C, float)[:3, :3], np.asarray(T_S_C, float)[:3, 3]
        d = [(R[i, 0] * self._x + R[i, 1] * self._y + R[i, 2]).astype(np.float32) for i in range(3)]
        zbuf = np.full((self.height, self.width), np.inf, dtype=np.float32)
        image = np.zeros((self.height, self.width), dtype=np.float32)
        # 1. boxes and poles, nearest first, each inside its projected rectangle
        for kind, index, rect, z_min in self._visible(R, o):
            if zbuf[rect[0]:rect[1], rect[2]:rect[3]].max() < z_min:
                continue  # hidden behind nearer primitives everywhere in its rectangle
            obj = self.scene.boxes[index] if kind == 0 else self.scene.poles[index]
            hit = self._hit_box if kind == 0 else self._hit_pole
            hit(obj, o, d, rect, zbuf, image)
        # 2. the ground where nothing stands; 3. sky; 4. haze with distance
        self._ground(o, d, zbuf, image)
        sky = ~np.isfinite(zbuf)
        elevation = np.clip(d[2] / np.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2), 0.0, 1.0)
        sky_value = SKY_HORIZON + (SKY_ZENITH - SKY_HORIZON) * elevation
        haze = np.exp(-np.where(sky, 0.0, zbuf) / HAZE)
        image = np.where(sky, sky_value, image * haze + SKY_HORIZON * (1.0 - haze))
        return cv2.GaussianBlur(image.astype(np.float32), (0, 0), ANTIALIAS_SIGMA)

    def _visible(self, R, o):
        """``(kind, index, (v0, v1, u0, u1), nearest depth)`` of primitives in view, nearest first."""
        out = []
        for kind, corners in ((0, self._box_corners), (1, self._pole_corners)):
            if not len(corners):
                continue
            near = np.linalg.norm(corners.mean(axis=1) - o, axis=1)
            for index in np.flatnonzero(near < FAR):
                cam = (corners[index] - o) @ R
                rect = self._rect(cam)
                if rect is not None:
                    # the box's nearest point is no nearer than its corners' smallest depth, clipped
                    z_min = max(float(cam[:, 2].min()), 0.0) if kind == 0 else 0.0
                    out.append((near[index], kind, int(index), rect, z_min))
        out.sort(key=lambda item: item[0])
        return [item[1:] for item in out]

    def _rect(self, cam: np.ndarray):
        """Pixel rectangle covering the corners ``[8, 3]`` (camera frame) clipped at ``NEAR``."""
        front = cam[:, 2] > NEAR
        if not front.any():
            return None
        points = [cam[front]]
        a, b = cam[_EDGES[:, 0]], cam[_EDGES[:, 1]]
        cross = front[_EDGES[:, 0]] != front[_EDGES[:, 1]]
        if cross.any():
            w = (NEAR - a[cross, 2]) / (b[cross, 2] - a[cross, 2])
            points.append(a[cross] + w[:, None] * (b[cross] - a[cross]))
        P = np.vstack(points)
        u = self.K[0, 0] * P[:, 0] / P[:, 2] + self.K[0, 2]
        v = self.K[1, 1] * P[:, 1] / P[:, 2] + self.K[1, 2]
        u0, u1 = max(int(np.floor(u.min())) - 1, 0), min(int(np.ceil(u.max())) + 2, self.width)
        v0, v1 = max(int(np.floor(v.min())) - 1, 0), min(int(np.ceil(v.max())) + 2, self.height)
        return (v0, v1, u0, u1) if u0 < u1 and v0 < v1 else None

    # -- primitives --------------------------------------------------------------------------

    def _hit_box(self, box: Box, o, d, rect, zbuf, image) -> None:
        v0, v1, u0, u1 = rect
        # Python floats, not numpy float64 scalars, keep the per-pixel arithmetic in float32
        c, s = float(np.cos(box.yaw)), float(np.sin(box.yaw))
        dx, dy, dz = (a[v0:v1, u0:u1] for a in d)
        rel = [float(x) for x in o - box.center]
        half = [float(x) for x in box.half]
        origin = (c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1], rel[2])
        local = (c * dx + s * dy, -s * dx + c * dy, dz)
        t_near = np.full(dx.shape, -np.inf, dtype=np.float32)
        t_far = np.full(dx.shape, np.inf, dtype=np.float32)
        axis = np.zeros(dx.shape, dtype=np.int8)
        with np.errstate(divide="ignore", invalid="ignore"):
            for k in range(3):
                inv = 1.0 / local[k]
                t1, t2 = (-half[k] - origin[k]) * inv, (half[k] - origin[k]) * inv
                entry = np.minimum(t1, t2)
                axis = np.where(entry > t_near, np.int8(k), axis)
                t_near = np.maximum(t_near, entry)
                t_far = np.minimum(t_far, np.maximum(t1, t2))
        zslice = zbuf[v0:v1, u0:u1]
        win = (t_near <= t_far) & (t_near > 0) & (t_near < zslice)
        if not win.any():
            return
        t, ax = t_near[win], axis[win]
        p = [origin[k] + t * local[k][win] for k in range(3)]
        sign = -np.sign(np.choose(ax, [local[0][win], local[1][win], local[2][win]]))
        n_local = [np.where(ax == k, sign, 0.0) for k in range(3)]
        nx, ny = c * n_local[0] - s * n_local[1], s * n_local[0] + c * n_local[1]
        cos = np.abs(nx * dx[win] + ny * dy[win] + n_local[2] * dz[win]) / np.sqrt(
            dx[win] ** 2 + dy[win] ** 2 + dz[win] ** 2)
        footprint = t / self._focal / np.maximum(cos, 0.2)
        u = np.where(ax == 0, p[1], p[0])
        v = np.where(ax == 2, p[1], p[2] + half[2])
        value = self._wall(box.material, u, v, footprint, vertical=ax != 2)
        image[v0:v1, u0:u1][win] = value * _light(nx, ny, n_local[2])
        zslice[win] = t

    def _hit_pole(self, pole: Pole, o, d, rect, zbuf, image) -> None:
        v0, v1, u0, u1 = rect
        dx, dy, dz = (a[v0:v1, u0:u1] for a in d)
        ox, oy = float(o[0] - pole.xy[0]), float(o[1] - pole.xy[1])
        a = dx * dx + dy * dy
        b = 2.0 * (ox * dx + oy * dy)
        disc = b * b - 4.0 * a * (ox * ox + oy * oy - float(pole.radius) ** 2)
        with np.errstate(invalid="ignore", divide="ignore"):
            t = (-b - np.sqrt(disc)) / (2.0 * a)
        z = float(o[2]) + t * dz
        zslice = zbuf[v0:v1, u0:u1]
        win = (disc > 0) & (t > 0) & (z >= 0) & (z <= pole.height) & (t < zslice)
        if not win.any():
            return
        t = t[win]
        hx, hy = (ox + t * dx[win]) / pole.radius, (oy + t * dy[win]) / pole.radius
        cos = np.abs(hx * dx[win] + hy * dy[win]) / np.sqrt(a[win] + dz[win] ** 2)
        footprint = t / self._focal / np.maximum(cos, 0.2)
        value = self._wall(pole.material, np.arctan2(hy, hx) * pole.radius, z[win], footprint, vertical=None)
        image[v0:v1, u0:u1][win] = value * _light(hx, hy, 0.0)
        zslice[win] = t

    def _wall(self, material: Material, u, v, footprint, vertical) -> np.ndarray:
        """Albedo of a textured surface at surface coordinates ``(u, v)`` metres (v up a wall)."""
        noise = self.scene.textures[material.texture].sample(u + material.offset[0], v + material.offset[1],
                                                             footprint)
        value = material.albedo * (1.0 + material.contrast * noise)
        if material.windows is None or vertical is None:
            return value
        return self._windows(material.windows, value, u, v, footprint, noise, vertical)

    @staticmethod
    def _windows(grid: WindowGrid, wall, u, v, footprint, noise, vertical):
        """Blend a repetitive grid of framed windows into a wall (box-filtered, so no aliasing)."""
        def grid_cover(margin):
            cu = pulse_coverage(u, grid.spacing, 0.5 * (grid.spacing - grid.width) - margin,
                                0.5 * (grid.spacing + grid.width) + margin, footprint)
            cv = pulse_coverage(v, grid.floor, grid.sill - margin, grid.sill + grid.height + margin, footprint)
            return cu * cv * vertical * (v > grid.ground)

        glass = grid_cover(0.0)
        frame = np.clip(grid_cover(0.09) - glass, 0.0, 1.0)
        pane = grid.glass * (1.0 + 0.8 * noise)
        return wall * (1.0 - glass - frame) + 0.9 * frame + pane * glass

    def _ground(self, o, d, zbuf, image) -> None:
        """The road plane z = 0: asphalt and markings, curb, paving, and dirt beyond."""
        with np.errstate(divide="ignore"):
            t = np.where(d[2] < -1e-6, -float(o[2]) / d[2], np.inf).astype(np.float32)
        win = (t < zbuf) & (t < FAR)
        if not win.any():
            return
        t = t[win]
        dx, dy, dz = d[0][win], d[1][win], d[2][win]
        x, y = float(o[0]) + t * dx, float(o[1]) + t * dy
        cos = np.abs(dz) / np.sqrt(dx * dx + dy * dy + dz * dz)
        footprint = t / self._focal / np.maximum(cos, 0.05)
        image[win] = self._ground_albedo(x, y, footprint) * _light(0.0, 0.0, 1.0)
        zbuf[win] = t

    def _ground_albedo(self, x, y, footprint) -> np.ndarray:
        road = self.scene.road
        _, nearest = self._road_tree.query(np.column_stack([x, y]))
        heading = road.heading[nearest]
        rx, ry = x - road.xy[nearest, 0], y - road.xy[nearest, 1]
        s = road.s[nearest] + np.cos(heading) * rx + np.sin(heading) * ry
        lateral = np.abs(-np.sin(heading) * rx + np.cos(heading) * ry)
        tex = self.scene.textures
        grain = tex[ASPHALT].sample(x, y, footprint) + 0.8 * tex[ASPHALT_COARSE].sample(0.7 * x - 0.7 * y + 13.0,
                                                                                        0.7 * x + 0.7 * y, footprint)
        asphalt = 0.3 * (1.0 + 0.4 * grain)
        paint = band_coverage(lateral, 0.0, 0.07, footprint) * pulse_coverage(s, 9.0, 0.0, 3.0, footprint)
        edge = ROAD_HALF_WIDTH - PARKING_WIDTH
        paint = paint + band_coverage(lateral, edge - 0.06, edge + 0.06, footprint)
        road_value = asphalt + paint * (0.75 * (1.0 + 0.1 * grain) - asphalt)
        paving = tex[PAVING].sample(x, y, footprint)
        joints = np.maximum(pulse_coverage(s, 0.6, 0.0, 0.03, footprint),
                            pulse_coverage(lateral, 0.6, 0.0, 0.03, footprint))
        walk = 0.55 * (1.0 + 0.25 * paving) * (1.0 - 0.5 * joints)
        dirt = 0.38 * (1.0 + 0.45 * paving)
        curb = band_coverage(lateral, ROAD_HALF_WIDTH, ROAD_HALF_WIDTH + 0.2, footprint)
        value = np.where(lateral < ROAD_HALF_WIDTH, road_value,
                         np.where(lateral < ROAD_HALF_WIDTH + SIDEWALK_WIDTH + 1.5, walk, dirt))
        return value + curb * (0.7 - value)
