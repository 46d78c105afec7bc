"""The viewer's two cameras in float64: the same matrices three.js builds in the browser.

A transcription of ``web/src/three/camera.ts`` (``CameraRig.apply``) and of
the three.js functions it relies on (``Matrix4.lookAt``,
``makeOrthographic``, ``makePerspective``), so the server's picture of a view
is the browser's. The world frame is the tileset frame minus ``origin``, with
z multiplied by the vertical exaggeration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FOV_DEG = 45.0  # core/params FOV_DEG: vertical field of view, also sets the map scale
D2R = math.pi / 180.0


@dataclass
class CameraView:
    """The camera part of the view state (``View`` of core/params).

    Attributes
    ----------
    target : (3,) float
        Point looked at, absolute projected coordinates (unexaggerated).
    distance : float
        Camera to target, metres; in map projection the visible height is
        ``2 * distance * tan(FOV_DEG / 2)``.
    heading : float
        Degrees clockwise from north of the viewing direction.
    tilt : float
        Degrees from straight down.
    projection : {"map", "3d"}
    """

    target: tuple[float, float, float]
    distance: float
    heading: float = 0.0
    tilt: float = 0.0
    projection: str = "map"


@dataclass
class Camera:
    """Matrices of one frame (column-vector convention, float64).

    Attributes
    ----------
    view : (4, 4)
        World -> camera (three's ``matrixWorldInverse``).
    projection : (4, 4)
        Camera -> clip (WebGL depth range).
    position : (3,)
        Camera position in the world frame.
    orthographic : bool
    near, far : float
    """

    view: npt.NDArray[np.float64]
    projection: npt.NDArray[np.float64]
    position: npt.NDArray[np.float64]
    orthographic: bool
    near: float
    far: float
    width: int
    height: int

    def world(self) -> npt.NDArray[np.float64]:
        """Camera -> world (three's ``matrixWorld``)."""
        return np.asarray(np.linalg.inv(self.view), dtype=np.float64)

    mpp: float = 1.0


def look_at(
    eye: npt.NDArray[np.float64], target: npt.NDArray[np.float64], up: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Camera -> world rotation and position as three's ``Object3D.lookAt`` for a camera sets it."""
    z = eye - target
    if np.dot(z, z) == 0:
        z = np.array([0.0, 0.0, 1.0])
    z = z / np.linalg.norm(z)
    x = np.cross(up, z)
    if np.dot(x, x) == 0:
        # three nudges z when up and z are parallel
        z = z.copy()
        if abs(up[2]) == 1:
            z[0] += 0.0001
        else:
            z[2] += 0.0001
        z = z / np.linalg.norm(z)
        x = np.cross(up, z)
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, eye
    return m


def orthographic(left: float, right: float, top: float, bottom: float, near: float, far: float) -> npt.NDArray[np.float64]:
    w, h, p = 1.0 / (right - left), 1.0 / (top - bottom), 1.0 / (far - near)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1], m[2, 2] = 2 * w, 2 * h, -2 * p
    m[0, 3], m[1, 3], m[2, 3] = -(right + left) * w, -(top + bottom) * h, -(far + near) * p
    m[3, 3] = 1
    return m


def perspective(fov_deg: float, aspect: float, near: float, far: float) -> npt.NDArray[np.float64]:
    top = near * math.tan(D2R * 0.5 * fov_deg)
    height = 2 * top
    width = aspect * height
    left = -0.5 * width
    right, bottom = left + width, top - height
    m = np.zeros((4, 4))
    m[0, 0] = 2 * near / (right - left)
    m[1, 1] = 2 * near / (top - bottom)
    m[0, 2] = (right + left) / (right - left)
    m[1, 2] = (top + bottom) / (top - bottom)
    m[2, 2] = -(far + near) / (far - near)
    m[2, 3] = -2 * far * near / (far - near)
    m[3, 2] = -1
    return m


def build_camera(
    v: CameraView,
    width: int,
    height: int,
    origin: tuple[float, float, float],
    extent: float,
    z_range: tuple[float, float],
    exaggeration: float,
) -> Camera:
    """The camera of ``CameraRig.apply`` for a ``width`` x ``height`` picture.

    Parameters
    ----------
    origin : (3,)
        Tileset origin (world = tileset - origin, z scaled).
    extent : float
        Horizontal size of the data (m), for the clip planes.
    z_range : (2,)
        Elevation range of the data (m).
    """
    w, h = max(1, int(width)), max(1, int(height))
    tilt = 0.0 if v.projection == "map" else min(90.0, max(0.0, v.tilt))
    heading = ((v.heading % 360) + 360) % 360
    psi, t = heading * D2R, tilt * D2R
    tx, ty, tz = v.target
    target = np.array([tx - origin[0], ty - origin[1], (tz - origin[2]) * exaggeration])
    mpp = 2 * v.distance * math.tan(FOV_DEG * D2R / 2) / h
    direction = np.array([-math.sin(t) * math.sin(psi), -math.sin(t) * math.cos(psi), math.cos(t)])
    up = np.array([math.cos(t) * math.sin(psi), math.cos(t) * math.cos(psi), math.sin(t)])
    zspan = max(1e-6, (z_range[1] - z_range[0]) * exaggeration)
    reach = max(extent, zspan) * 4 + abs(target[2])
    if v.projection == "map":
        hw, hh = mpp * w / 2, mpp * h / 2
        near, far = 0.0, 2 * reach
        eye = target + direction * reach
        proj = orthographic(-hw, hw, hh, -hh, near, far)
        ortho = True
    else:
        d = v.distance
        near, far = max(d / 1000, 1e-3), d + 2 * reach
        eye = target + direction * d
        proj = perspective(FOV_DEG, w / h, near, far)
        ortho = False
    world = look_at(eye, target, up)
    return Camera(
        view=np.asarray(np.linalg.inv(world), dtype=np.float64), projection=proj, position=eye, orthographic=ortho,
        near=near, far=far, width=w, height=h, mpp=mpp,
    )
