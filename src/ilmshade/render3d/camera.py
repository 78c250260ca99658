"""An orbit camera, as maths only: no input handling, no OpenGL (the viewer maps mouse to it).

World axes are those of :mod:`ilmshade.render3d.mesh`: x east, y north, z up.
The camera sits on a sphere around a ``target`` point:

- ``azimuth``: the compass direction from the target to the camera, degrees
  clockwise from north (the light's convention, SPEC §3); 180 puts the camera
  in the south looking north, so north is at the top of the picture;
- ``elevation``: degrees above the horizon, within (−90, 90]; 90 looks
  straight down with north up the picture;
- ``distance``: from the target, in ground units.

Matrices are 4×4 float64 numpy arrays for column vectors (``clip = P · V · p``),
OpenGL's conventions (camera looking along −z, clip depth −w..w).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

__all__ = ["OrbitCamera", "perspective", "look_at", "check_distance"]

#: Directions whose extreme points stand for a scene when a turntable is fitted.
EXTREME_DIRECTIONS = 2048


def _extreme_points(points: np.ndarray, centre: np.ndarray, count: int = EXTREME_DIRECTIONS) -> np.ndarray:
    """The points farthest along each of ``count`` directions spread over the sphere (the hull's, nearly)."""
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    ring = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    turn = math.pi * (3.0 - math.sqrt(5.0)) * i  # a Fibonacci sphere
    directions = np.stack([ring * np.cos(turn), ring * np.sin(turn), z], axis=1)
    relative = np.ascontiguousarray((points - centre).T)
    chosen: set[int] = set()
    for start in range(0, count, 128):
        chosen.update(np.argmax(directions[start:start + 128] @ relative, axis=1).tolist())
    return points[sorted(chosen)]

#: Elevations are kept within this many degrees of straight down / straight up.
ELEVATION_LIMIT = 89.999

#: A given camera distance may be at most this many times the scene's radius: farther,
#: the terrain is under a pixel, and near ~1e16 times the clip planes meet (near = far
#: in float64: ``--distance 1e20`` divided by zero in :func:`perspective`).
MAX_DISTANCE_RATIO = 1e4


def check_distance(distance: float, scene_radius: float) -> float:
    """``distance`` if it is a positive number at most :data:`MAX_DISTANCE_RATIO` scene radii.

    Examples
    --------
    >>> check_distance(500.0, 100.0)
    500.0
    >>> check_distance(1e20, 100.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: camera distance 1e+20 is more than 10,000 times the terrain's radius (100 ground units), ...
    """
    if isinstance(distance, bool) or not isinstance(distance, (int, float, np.integer, np.floating)) \
            or not math.isfinite(distance) or distance <= 0:
        raise ValueError(f"camera distance must be a positive number; got {distance!r}")
    if distance > MAX_DISTANCE_RATIO * scene_radius:
        raise ValueError(
            f"camera distance {distance:g} is more than {MAX_DISTANCE_RATIO:,.0f} times the terrain's "
            f"radius ({scene_radius:,.4g} ground units), where it would be lost from view; give a "
            f"distance up to {MAX_DISTANCE_RATIO * scene_radius:.4g}, or none to see all of it")
    return float(distance)


def perspective(fov_y: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection (``gluPerspective``).

    Parameters
    ----------
    fov_y : float
        Vertical field of view, degrees.
    aspect : float
        Width / height of the viewport.
    near, far : float
        Distances of the clip planes, 0 < near < far.

    Examples
    --------
    >>> P = perspective(90.0, 1.0, 1.0, 3.0)
    >>> p = P @ [0.0, 1.0, -1.0, 1.0]
    >>> [round(float(v / p[3]), 6) for v in p[:3]]   # top of the near plane
    [0.0, 1.0, -1.0]
    """
    f = 1.0 / math.tan(math.radians(fov_y) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def look_at(eye, right, up, forward) -> np.ndarray:
    """View matrix from the eye and an orthonormal camera frame.

    ``forward`` points from the eye into the scene; the camera looks along
    its −z, so the frame (right, up, −forward) becomes (x, y, z).
    """
    eye = np.asarray(eye, dtype=np.float64)
    m = np.eye(4)
    m[0, :3] = right
    m[1, :3] = up
    m[2, :3] = -np.asarray(forward, dtype=np.float64)
    m[:3, 3] = -m[:3, :3] @ eye
    return m


@dataclass
class OrbitCamera:
    """A perspective camera orbiting a target point.

    Parameters
    ----------
    target : (x, y, z)
        The point looked at, ground units.
    azimuth : float
        Compass direction from the target to the camera, degrees (180 = south).
    elevation : float
        Degrees above the horizon.
    distance : float
        From the target, ground units (> 0).
    fov_y : float
        Vertical field of view, degrees.
    scene_radius : float
        Radius of a sphere around the target holding the scene; sets the
        clip planes and the zoom limits.

    Examples
    --------
    >>> cam = OrbitCamera(target=(0, 0, 0), azimuth=180, elevation=0, distance=10)
    >>> [round(float(v), 6) for v in cam.eye]   # south of the target
    [0.0, -10.0, 0.0]
    >>> cam.orbit(90, 0).azimuth                # a quarter turn clockwise: west
    270.0
    """

    target: tuple = (0.0, 0.0, 0.0)
    azimuth: float = 180.0
    elevation: float = 40.0
    distance: float = 1.0
    fov_y: float = 35.0
    scene_radius: float = 1.0
    _home: dict | None = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        self.target = tuple(float(v) for v in self.target)
        if len(self.target) != 3:
            raise ValueError(f"target must be three numbers (x, y, z); got {self.target!r}")
        for name in ("azimuth", "elevation", "distance", "fov_y", "scene_radius"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(value):
                raise ValueError(f"camera {name} must be a finite number; got {value!r}")
        if not -90.0 < self.elevation <= 90.0:
            raise ValueError(f"camera elevation must be in (-90, 90] degrees; got {self.elevation:g}")
        if self.distance <= 0:
            raise ValueError(f"camera distance must be positive; got {self.distance:g}")
        if not 1.0 <= self.fov_y <= 170.0:
            raise ValueError(f"field of view must be within 1..170 degrees; got {self.fov_y:g}")
        if self.scene_radius <= 0:
            raise ValueError(f"scene radius must be positive; got {self.scene_radius:g}")
        self.azimuth = float(self.azimuth) % 360.0
        self.elevation = float(min(self.elevation, ELEVATION_LIMIT))
        self.distance = float(self.distance)
        if self._home is None:
            self._home = dict(target=self.target, azimuth=self.azimuth, elevation=self.elevation,
                              distance=self.distance)

    # --- framing ---------------------------------------------------------------------------

    @classmethod
    def framing(cls, bounds, aspect: float = 4 / 3, *, azimuth: float = 180.0,
                elevation: float = 40.0, fov_y: float = 35.0, margin: float = 0.96,
                distance: float | None = None, points=None) -> OrbitCamera:
        """A camera that sees all of a scene, as close as it can, centred in the picture.

        Parameters
        ----------
        bounds : array_like, shape (2, 3)
            ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` (e.g. ``TerrainMesh.bounds``).
        aspect : float
            Width / height of the picture.
        azimuth, elevation, fov_y : float
            As for :class:`OrbitCamera`.
        margin : float
            Fraction of the half-width and half-height the scene may fill (0.96:
            a 2 % border each side).
        distance : float, optional
            Use this distance instead of the fitted one (the target is still centred).
        points : array_like, shape (n, 3), optional
            Points of the scene to fit (e.g. a sample of the mesh's vertices);
            default the box's eight corners. Points fit tighter: a terrain
            rarely reaches the top corners of its box.

        Returns
        -------
        OrbitCamera
            Every point (or corner) projects inside the picture.

        Examples
        --------
        >>> cam = OrbitCamera.framing([[-50, -50, 0], [50, 50, 10]], aspect=1.0, elevation=90)
        >>> [round(v, 3) + 0.0 for v in cam.target], round(cam.distance, 1)
        ([0.0, 0.0, 5.0], 170.2)
        """
        box = np.asarray(bounds, dtype=np.float64)
        if box.shape != (2, 3) or not np.all(np.isfinite(box)):
            raise ValueError(f"bounds must be [[xmin, ymin, zmin], [xmax, ymax, zmax]]; got {bounds!r}")
        if isinstance(aspect, bool) or not isinstance(aspect, (int, float)) or not math.isfinite(aspect) \
                or aspect <= 0:
            raise ValueError(f"aspect must be a positive number; got {aspect!r}")
        if points is None:
            pick = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
            pts = box[pick, [0, 1, 2]]
        else:
            pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
            pts = pts[np.all(np.isfinite(pts), axis=1)]
            if len(pts) == 0:
                pts = box
        centre = box.mean(axis=0)
        radius = max(float(np.linalg.norm(box[1] - box[0])) / 2.0, 1e-6)
        if distance is not None:
            check_distance(distance, radius)
        cam = cls(target=tuple(centre), azimuth=azimuth, elevation=elevation,
                  distance=distance if distance is not None else radius, fov_y=fov_y,
                  scene_radius=radius)
        # Fit the distance about the target, then move the target to centre what is seen; repeat.
        for _ in range(4):
            if distance is None:
                cam.distance = cam._fit_distance(pts - np.asarray(cam.target), aspect, margin)
            ndc = cam.project(pts, aspect)
            cx = (ndc[:, 0].min() + ndc[:, 0].max()) / 2.0
            cy = (ndc[:, 1].min() + ndc[:, 1].max()) / 2.0
            cam = cam.pan(cx * aspect / 2.0, cy / 2.0)
        if distance is None:
            cam.distance = cam._fit_distance(pts - np.asarray(cam.target), aspect, margin)
        reach = float(np.linalg.norm(pts - np.asarray(cam.target), axis=1).max())
        cam.scene_radius = max(radius, reach, 1e-6)
        cam._home = dict(target=cam.target, azimuth=cam.azimuth, elevation=cam.elevation,
                         distance=cam.distance)
        return cam

    @classmethod
    def turntable(cls, bounds, aspect: float = 4 / 3, *, frames: int = 120, azimuth: float = 180.0,
                  elevation: float = 40.0, fov_y: float = 35.0, margin: float = 0.96,
                  distance: float | None = None, points=None) -> OrbitCamera:
        """The first camera of a turn whose every frame sees all of a scene.

        The target lies on the turn's axis, the vertical line through the centre of
        the box, so the scene turns in place; the distance is the smallest at which
        the scene fits at each of the ``frames`` azimuths ``azimuth + 360·i /
        frames`` (one distance for the whole turn: no jump, no breathing), and the
        target's height on the axis the one that makes that distance least (the
        near corners, larger in perspective, get the room they need). Frame ``i``
        is ``camera.orbit(360·i / frames, 0)``.

        Parameters
        ----------
        bounds, aspect, elevation, fov_y, margin, points
            As for :meth:`framing`.
        frames : int
            Frames in the turn (≥ 1).
        azimuth : float
            The first frame's.
        distance : float, optional
            Use this distance instead of the fitted one.

        Examples
        --------
        A long thin box fits across the picture and, a quarter turn on, along it:

        >>> cam = OrbitCamera.turntable([[-100, -5, 0], [100, 5, 1]], 1.0, frames=4, elevation=90)
        >>> [round(v, 3) + 0.0 for v in cam.target[:2]]
        [0.0, 0.0]
        >>> all(abs(cam.orbit(a, 0).project([[-100, -5, 0], [100, 5, 1]], 1.0)[:, :2]).max() <= 0.96
        ...     for a in (0, 90, 180, 270))
        True
        """
        start = cls.framing(bounds, aspect, azimuth=azimuth, elevation=elevation, fov_y=fov_y,
                            margin=margin, distance=distance, points=points)
        box = np.asarray(bounds, dtype=np.float64)
        if points is None:
            pts = box[np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)]), [0, 1, 2]]
        else:
            pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
            pts = pts[np.all(np.isfinite(pts), axis=1)]
            if len(pts) == 0:
                pts = box
        if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 1:
            raise ValueError(f"frames must be a whole number ≥ 1; got {frames!r}")
        centre = (np.minimum(box[0], pts.min(axis=0)) + np.maximum(box[1], pts.max(axis=0))) / 2.0
        cam = replace(start, target=(float(centre[0]), float(centre[1]), float(centre[2])))
        turns = [360.0 * i / frames for i in range(int(frames))]

        def fitted(height: float, points: np.ndarray, angles) -> float:
            relative = points - np.array([centre[0], centre[1], height])
            return max(cam.orbit(a, 0.0)._fit_distance(relative, aspect, margin) for a in angles)

        if distance is None:
            # What a camera must hold is a max of linear functions of the points, so only the
            # points extreme in some direction count: those of many directions stand for all, and
            # every frame is fitted to them (3000 frames of 40,000 points would take seconds).
            sample = _extreme_points(pts, centre)
            # The target's height: a golden-section search on some of the azimuths.
            angles = turns[:: max(1, len(turns) // 16)]
            span = float(np.ptp(pts[:, 2])) + float(np.linalg.norm(np.ptp(pts[:, :2], axis=0)))
            low, high = float(centre[2]) - span / 2.0, float(centre[2]) + span / 2.0
            ratio = (math.sqrt(5.0) - 1.0) / 2.0
            a, b = high - ratio * (high - low), low + ratio * (high - low)
            fa, fb = fitted(a, sample, angles), fitted(b, sample, angles)
            for _ in range(24):
                if fa <= fb:
                    high, b, fb = b, a, fa
                    a = high - ratio * (high - low)
                    fa = fitted(a, sample, angles)
                else:
                    low, a, fa = a, b, fb
                    b = low + ratio * (high - low)
                    fb = fitted(b, sample, angles)
            height = (low + high) / 2.0
            cam.target = (float(centre[0]), float(centre[1]), height)
            # Every frame from the extreme points, a few frames from all points; a thousandth more
            # for a direction between those sampled.
            cam.distance = 1.001 * max(fitted(height, sample, turns),
                                       fitted(height, pts, turns[:: max(1, len(turns) // 8)]))
        relative = pts - np.asarray(cam.target)
        reach = float(np.linalg.norm(relative, axis=1).max())
        cam.scene_radius = max(start.scene_radius, reach, 1e-6)
        cam._home = dict(target=cam.target, azimuth=cam.azimuth, elevation=cam.elevation,
                         distance=cam.distance)
        return cam

    def _fit_distance(self, relative, aspect: float, margin: float) -> float:
        """Smallest distance at which points (relative to the target) fit the view."""
        right, up, forward = self.frame
        x = relative @ right
        y = relative @ up
        depth = relative @ forward  # how far beyond the target, seen from the camera
        f = 1.0 / math.tan(math.radians(self.fov_y) / 2.0)
        # A point at camera depth (d + depth) projects to f·x / (aspect·(d + depth)).
        need = np.maximum(f * np.abs(x) / (aspect * margin), f * np.abs(y) / margin) - depth
        outside = 1.05 * float(np.max(-depth)) + 1e-9  # every point in front of the camera
        return float(max(need.max(), outside, 1e-6))

    # --- geometry --------------------------------------------------------------------------

    @property
    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit vectors (right, up, forward) of the camera in world axes."""
        az = math.radians(self.azimuth)
        el = math.radians(self.elevation)
        forward = -np.array([math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), math.sin(el)])
        right = np.array([-math.cos(az), math.sin(az), 0.0])
        up = np.array([-math.sin(az) * math.sin(el), -math.cos(az) * math.sin(el), math.cos(el)])
        return right, up, forward

    @property
    def eye(self) -> np.ndarray:
        """Position of the camera, world axes."""
        return np.asarray(self.target) - self.distance * self.frame[2]

    def clip_planes(self) -> tuple[float, float]:
        """(near, far) that hold the scene sphere, with near never 0."""
        r = self.scene_radius
        far = self.distance + 2.0 * r
        near = max(self.distance - 1.5 * r, far * 1e-4)
        return near, far

    def view_matrix(self) -> np.ndarray:
        """World → camera (4×4)."""
        right, up, forward = self.frame
        return look_at(self.eye, right, up, forward)

    def projection_matrix(self, aspect: float) -> np.ndarray:
        """Camera → clip (4×4) for a viewport of this width / height."""
        near, far = self.clip_planes()
        return perspective(self.fov_y, aspect, near, far)

    def view_projection(self, aspect: float) -> np.ndarray:
        """World → clip: ``projection · view``."""
        return self.projection_matrix(aspect) @ self.view_matrix()

    def pixels_per_unit(self, viewport_height: int) -> float:
        """Screen pixels that one ground unit at distance 1 spans (divide by the distance)."""
        return viewport_height / (2.0 * math.tan(math.radians(self.fov_y) / 2.0))

    # --- moving it (each returns a new camera) ---------------------------------------------

    def orbit(self, d_azimuth: float, d_elevation: float) -> OrbitCamera:
        """Turn around the target: azimuth and elevation change, in degrees."""
        elevation = min(max(self.elevation + d_elevation, -ELEVATION_LIMIT), ELEVATION_LIMIT)
        return replace(self, azimuth=(self.azimuth + d_azimuth) % 360.0, elevation=elevation)

    def zoom(self, factor: float) -> OrbitCamera:
        """Move towards (factor < 1) or away from (factor > 1) the target.

        The distance stays within 1% and 20 times the scene radius.
        """
        if not (math.isfinite(factor) and factor > 0):
            raise ValueError(f"zoom factor must be a positive number; got {factor!r}")
        r = self.scene_radius
        distance = min(max(self.distance * factor, 0.01 * r), 20.0 * r)
        return replace(self, distance=distance)

    def pan(self, dx: float, dy: float) -> OrbitCamera:
        """Slide the target across the view by fractions of the view's height at the target.

        ``dx`` > 0 moves the scene content to the left (the camera to the
        right), ``dy`` > 0 moves the camera up the picture.
        """
        right, up, _ = self.frame
        span = 2.0 * self.distance * math.tan(math.radians(self.fov_y) / 2.0)
        target = np.asarray(self.target) + span * (dx * right + dy * up)
        return replace(self, target=tuple(float(v) for v in target))

    def home(self) -> OrbitCamera:
        """The camera as first made (what a "reset view" key gives back)."""
        assert self._home is not None  # set by __post_init__
        return replace(self, **self._home)

    def project(self, points, aspect: float) -> np.ndarray:
        """Normalised device coordinates (x, y in −1..1 on screen) of world points.

        Examples
        --------
        >>> cam = OrbitCamera(target=(0, 0, 0), azimuth=180, elevation=90, distance=10)
        >>> [round(float(v), 6) for v in cam.project([[0, 0, 0]], 1.0)[0][:2]]
        [0.0, 0.0]
        """
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        homo = np.hstack([pts, np.ones((len(pts), 1))]) @ self.view_projection(aspect).T
        return homo[:, :3] / homo[:, 3:4]
