"""Headless rendering of the truck-and-trailer rig with numpy only.

``render_rgb`` draws one frame into a ``uint8`` array of shape
``(height, width, 3)``; it imports nothing beyond numpy, so it works on any
headless machine. ``HumanRenderer`` shows such frames in a pygame-ce window
(``render_mode="human"``); pygame is imported lazily, only when a
``HumanRenderer`` is built.

Geometry (docs/environment.md's Conventions), world units, angles in degrees: the dock is the
origin and ``(x, y)`` is the centre of the trailer's rear. ``alpha`` is the
angle from the +y axis to the trailer's heading (rear to hitch), positive
towards +x, so the hitch is at ``(x + L_T sin(alpha), y + L_T cos(alpha))``.
The cab heading is ``alpha + beta`` and the cab's front is
``hitch + L_C (sin(alpha + beta), cos(alpha + beta))``.

The world box ``[-x_limit, x_limit] x [-margin, y_max]`` is fitted into the
image keeping the aspect ratio, y up. The rig is drawn at true scale, with a
minimum pixel width so that it stays visible in small images. Anything off the
image is clipped, never an error.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import lru_cache
from typing import Any

import numpy as np

__all__ = [
    "BACKGROUND_COLOR",
    "BOUNDS_COLOR",
    "CAB_COLOR",
    "DOCK_COLOR",
    "DOCK_WINDOW_COLOR",
    "HITCH_COLOR",
    "OUTSIDE_COLOR",
    "PATH_COLOR",
    "REAR_COLOR",
    "TRAILER_COLOR",
    "HumanRenderer",
    "render_rgb",
    "world_to_pixel",
]

# Colours (RGB), all distinct, so that tests and users can find elements by colour.
OUTSIDE_COLOR = (200, 200, 200)  # image area outside the workspace
BACKGROUND_COLOR = (245, 245, 238)  # inside the workspace
BOUNDS_COLOR = (90, 90, 90)  # workspace bounds
DOCK_COLOR = (30, 30, 30)  # the dock line y = 0
DOCK_WINDOW_COLOR = (30, 170, 60)  # the docking window |x| <= tol_x at the dock
PATH_COLOR = (150, 70, 190)  # past rear positions
TRAILER_COLOR = (40, 90, 210)
CAB_COLOR = (235, 125, 25)
HITCH_COLOR = (0, 0, 0)
REAR_COLOR = (210, 30, 30)

TRAILER_WIDTH = 3.0  # world units
CAB_WIDTH = 3.0  # world units
MIN_RIG_WIDTH_PX = 4.0  # the rig is never drawn thinner than this
MARGIN_PX = 12  # image margin around the world box
Y_MARGIN_FRACTION = 0.03  # world box extends this fraction of y_max below the dock

_DEFAULTS = {"v": 1.0, "cab_length": 2.0, "trailer_length": 8.0}


# ------------------------------------------------------------------------ coordinates


def _transform(width: int, height: int, y_max: float, x_limit: float) -> tuple[float, float, float]:
    """Return (scale, x0, y0): column = x0 + scale * x, row = y0 - scale * y."""
    y_lo = -Y_MARGIN_FRACTION * y_max
    world_w = 2.0 * x_limit
    world_h = y_max - y_lo
    avail_w = max(width - 2 * MARGIN_PX, 1)
    avail_h = max(height - 2 * MARGIN_PX, 1)
    scale = min(avail_w / world_w, avail_h / world_h)
    # Centre the world box in the image.
    x0 = width / 2.0
    y0 = height / 2.0 + scale * (y_lo + y_max) / 2.0
    return scale, x0, y0


def world_to_pixel(
    x: Any,
    y: Any,
    *,
    width: int = 600,
    height: int = 600,
    y_max: float = 300.0,
    x_limit: float = 100.0,
) -> tuple[Any, Any]:
    """Map world (x, y) to pixel (column, row), as floats; row 0 is the top."""
    scale, x0, y0 = _transform(width, height, y_max, x_limit)
    col = x0 + scale * np.asarray(x, dtype=float)
    row = y0 - scale * np.asarray(y, dtype=float)
    return col, row


# ------------------------------------------------------------------ raster primitives


def _bbox(
    cols: np.ndarray, rows: np.ndarray, pad: float, width: int, height: int
) -> tuple[int, int, int, int] | None:
    """Integer pixel bounding box [c0, c1) x [r0, r1) clipped to the image, or None."""
    if not (np.all(np.isfinite(cols)) and np.all(np.isfinite(rows))):
        return None
    c0 = max(float(cols.min()) - pad, 0.0)
    c1 = min(float(cols.max()) + pad + 1.0, float(width))
    r0 = max(float(rows.min()) - pad, 0.0)
    r1 = min(float(rows.max()) + pad + 1.0, float(height))
    if c0 >= c1 or r0 >= r1:
        return None
    return int(c0), math.ceil(c1), int(r0), math.ceil(r1)


def _fill_oriented_rect(
    img: np.ndarray,
    p0: tuple[float, float],
    u: tuple[float, float],
    length: float,
    half_width: float,
    color: tuple[int, int, int],
) -> None:
    """Fill the rectangle from pixel p0 along unit vector u, +-half_width wide."""
    height, width = img.shape[:2]
    ux, uy = u
    nx, ny = -uy, ux
    px0, py0 = p0
    corners_c = np.array(
        [px0 + s * nx * half_width + t * ux for s in (-1, 1) for t in (0.0, length)]
    )
    corners_r = np.array(
        [py0 + s * ny * half_width + t * uy for s in (-1, 1) for t in (0.0, length)]
    )
    box = _bbox(corners_c, corners_r, 1.0, width, height)
    if box is None:
        return
    c0, c1, r0, r1 = box
    # Pixel centres relative to p0 (pixel (r, c) covers [c, c+1) x [r, r+1)).
    dc = (np.arange(c0, c1, dtype=float) + 0.5 - px0)[None, :]
    dr = (np.arange(r0, r1, dtype=float) + 0.5 - py0)[:, None]
    along = dc * ux + dr * uy
    across = dc * nx + dr * ny
    mask = (along >= 0.0) & (along <= length) & (np.abs(across) <= half_width)
    img[r0:r1, c0:c1][mask] = color


def _fill_disc(
    img: np.ndarray,
    centre: tuple[float, float],
    radius: float,
    color: tuple[int, int, int],
) -> None:
    height, width = img.shape[:2]
    cx, cy = centre
    box = _bbox(np.array([cx]), np.array([cy]), radius + 1.0, width, height)
    if box is None:
        return
    c0, c1, r0, r1 = box
    dc = (np.arange(c0, c1, dtype=float) + 0.5 - cx)[None, :]
    dr = (np.arange(r0, r1, dtype=float) + 0.5 - cy)[:, None]
    mask = dc * dc + dr * dr <= radius * radius
    img[r0:r1, c0:c1][mask] = color


@lru_cache(maxsize=16)
def _disc_offsets(radius: int) -> np.ndarray:
    r = np.arange(-radius, radius + 1)
    dr, dc = np.meshgrid(r, r, indexing="ij")
    keep = dr * dr + dc * dc <= radius * radius + radius  # slightly round, never empty
    return np.stack([dr[keep], dc[keep]], axis=1)


def _draw_polyline(
    img: np.ndarray,
    cols: np.ndarray,
    rows: np.ndarray,
    radius: int,
    color: tuple[int, int, int],
) -> None:
    """Draw a thick polyline through pixel points (vectorised; clipped to the image)."""
    height, width = img.shape[:2]
    cols = np.asarray(cols, dtype=float)
    rows = np.asarray(rows, dtype=float)
    if cols.size == 0:
        return
    if cols.size == 1:
        cols = np.repeat(cols, 2)
        rows = np.repeat(rows, 2)
    ax, ay, bx, by = cols[:-1], rows[:-1], cols[1:], rows[1:]
    ok = np.isfinite(ax) & np.isfinite(ay) & np.isfinite(bx) & np.isfinite(by)
    ax, ay, bx, by = ax[ok], ay[ok], bx[ok], by[ok]
    if ax.size == 0:
        return
    # Liang-Barsky clip of every segment to the image grown by the pen radius.
    pad = radius + 2.0
    xmin, xmax, ymin, ymax = -pad, width + pad, -pad, height + pad
    dx, dy = bx - ax, by - ay
    t0 = np.zeros_like(ax)
    t1 = np.ones_like(ax)
    keep = np.ones(ax.shape, dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        edges = ((-dx, ax - xmin), (dx, xmax - ax), (-dy, ay - ymin), (dy, ymax - ay))
        for p, q in edges:
            parallel = p == 0.0
            keep &= ~(parallel & (q < 0.0))
            t = q / p
            entering = (p < 0.0) & ~parallel
            leaving = (p > 0.0) & ~parallel
            t0 = np.where(entering, np.maximum(t0, t), t0)
            t1 = np.where(leaving, np.minimum(t1, t), t1)
    keep &= t0 <= t1
    if not keep.any():
        return
    ax, ay, dx, dy, t0, t1 = ax[keep], ay[keep], dx[keep], dy[keep], t0[keep], t1[keep]
    sx, sy = ax + t0 * dx, ay + t0 * dy
    ex, ey = ax + t1 * dx, ay + t1 * dy
    seg_len = np.hypot(ex - sx, ey - sy)
    # Sample each clipped segment every half pixel, endpoints included.
    n = np.ceil(seg_len / 0.5).astype(np.int64) + 1
    seg = np.repeat(np.arange(n.size), n)
    start = np.cumsum(n) - n
    k = np.arange(seg.size) - start[seg]
    frac = k / np.maximum(n[seg] - 1, 1)
    pc = sx[seg] + frac * (ex - sx)[seg]
    pr = sy[seg] + frac * (ey - sy)[seg]
    ic = np.floor(pc).astype(np.int64)
    ir = np.floor(pr).astype(np.int64)
    off = _disc_offsets(int(radius))
    rr = (ir[:, None] + off[None, :, 0]).ravel()
    cc = (ic[:, None] + off[None, :, 1]).ravel()
    inside = (rr >= 0) & (rr < height) & (cc >= 0) & (cc < width)
    img[rr[inside], cc[inside]] = color


# ------------------------------------------------------------------------------ scene


@lru_cache(maxsize=8)
def _background(width: int, height: int, y_max: float, x_limit: float, tol_x: float) -> np.ndarray:
    """The static part of the frame: workspace, bounds, dock line and docking window."""
    img = np.empty((height, width, 3), dtype=np.uint8)
    img[:] = OUTSIDE_COLOR
    scale, _, _ = _transform(width, height, y_max, x_limit)

    def w2p(x: float, y: float) -> tuple[float, float]:
        c, r = world_to_pixel(x, y, width=width, height=height, y_max=y_max, x_limit=x_limit)
        return float(c), float(r)

    # Workspace interior.
    c_lo, r_hi = w2p(-x_limit, 0.0)
    c_hi, r_lo = w2p(x_limit, y_max)
    img[
        max(round(r_lo), 0) : min(round(r_hi), height),
        max(round(c_lo), 0) : min(round(c_hi), width),
    ] = BACKGROUND_COLOR
    # Bounds: sides and top (the bottom is the dock line).
    _draw_polyline(
        img,
        np.array([c_lo, c_lo, c_hi, c_hi]),
        np.array([r_hi, r_lo, r_lo, r_hi]),
        1,
        BOUNDS_COLOR,
    )
    # Dock line y = 0 across the workspace.
    _draw_polyline(img, np.array([c_lo, c_hi]), np.array([r_hi, r_hi]), 1, DOCK_COLOR)
    # Docking window: a green bar |x| <= tol_x hanging just below the dock line.
    half = max(tol_x * scale, 3.0)
    depth = max(0.6 * Y_MARGIN_FRACTION * y_max * scale, 5.0)
    cx, r_dock = w2p(0.0, 0.0)
    r0 = math.floor(r_dock - 1.0)
    r1 = math.ceil(r_dock + depth)
    c0 = math.floor(cx - half)
    c1 = math.ceil(cx + half)
    img[max(r0, 0) : min(r1, height), max(c0, 0) : min(c1, width)] = DOCK_WINDOW_COLOR
    img.setflags(write=False)
    return img


def _param(params: Any, name: str) -> float:
    if params is None:
        return _DEFAULTS[name]
    if isinstance(params, Mapping):
        value = params.get(name, _DEFAULTS[name])
    else:
        value = getattr(params, name, _DEFAULTS[name])
    return float(value)


def render_rgb(
    state: Any,
    params: Any,
    path: Any = None,
    *,
    width: int = 600,
    height: int = 600,
    y_max: float = 300.0,
    x_limit: float = 100.0,
    tol_x: float = 3.0,
) -> np.ndarray:
    """Draw one frame as a ``uint8`` array of shape ``(height, width, 3)``.

    Args:
        state: ``(x, y, alpha_deg, beta_deg)``: the trailer's rear centre, its
            heading from the +y axis (positive towards +x) and the cab's angle
            relative to the trailer.
        params: object or mapping with ``v``, ``cab_length`` and
            ``trailer_length`` (missing entries default to 1, 2 and 8; ``None``
            means all defaults).
        path: optional array-like ``(N, 2)`` of past rear positions ``(x, y)``,
            drawn as a polyline.
        width, height: image size in pixels.
        y_max, x_limit: workspace ``-x_limit <= x <= x_limit``, ``0 <= y <= y_max``.
        tol_x: half width of the docking window highlighted at the dock.

    The output is deterministic: equal inputs give identical arrays.
    """
    width = int(width)
    height = int(height)
    img = _background(width, height, float(y_max), float(x_limit), float(tol_x)).copy()
    scale, x0, y0 = _transform(width, height, float(y_max), float(x_limit))

    # Path of past rear positions.
    if path is not None:
        pts = np.asarray(path, dtype=float).reshape(-1, 2)
        if pts.shape[0] > 0:
            _draw_polyline(img, x0 + scale * pts[:, 0], y0 - scale * pts[:, 1], 1, PATH_COLOR)

    x, y, alpha_deg, beta_deg = (float(v) for v in state)
    if not all(math.isfinite(v) for v in (x, y, alpha_deg, beta_deg)):
        return img
    l_t = _param(params, "trailer_length")
    l_c = _param(params, "cab_length")
    alpha = math.radians(alpha_deg)
    heading = math.radians(alpha_deg + beta_deg)

    rear = (x0 + scale * x, y0 - scale * y)
    hitch_w = (x + l_t * math.sin(alpha), y + l_t * math.cos(alpha))
    hitch = (x0 + scale * hitch_w[0], y0 - scale * hitch_w[1])
    # Unit directions in pixel space (rows grow downwards).
    u_t = (math.sin(alpha), -math.cos(alpha))
    u_c = (math.sin(heading), -math.cos(heading))

    half_t = max(TRAILER_WIDTH * scale, MIN_RIG_WIDTH_PX) / 2.0
    half_c = max(CAB_WIDTH * scale, MIN_RIG_WIDTH_PX) / 2.0
    _fill_oriented_rect(img, rear, u_t, l_t * scale, half_t, TRAILER_COLOR)
    _fill_oriented_rect(img, hitch, u_c, l_c * scale, half_c, CAB_COLOR)
    _fill_disc(img, hitch, max(0.45 * half_t, 1.5), HITCH_COLOR)
    _fill_disc(img, rear, max(0.45 * half_t, 1.5), REAR_COLOR)
    return img


# ----------------------------------------------------------------------- human window


class HumanRenderer:
    """A pygame-ce window showing RGB frames at a fixed frame rate.

    pygame is imported when the renderer is built; if it is missing,
    ``gymnasium.error.DependencyNotInstalled`` is raised. The window opens on
    the first ``show``. If the user closes it, ``is_open`` becomes False and
    later ``show`` calls do nothing.
    """

    def __init__(self, width: int, height: int, fps: int = 30) -> None:
        try:
            import pygame
        except ImportError as e:
            from gymnasium.error import DependencyNotInstalled

            raise DependencyNotInstalled(
                'pygame-ce is not installed, run `pip install "truck-env[render]"`'
            ) from e
        self._pygame = pygame
        self.width = int(width)
        self.height = int(height)
        self.fps = fps
        self._window = None
        self._clock = None
        self.is_open = True

    def show(self, frame: np.ndarray) -> bool:
        """Blit an RGB frame ``(H, W, 3)``; return whether the window is open."""
        if not self.is_open:
            return False
        pygame = self._pygame
        if self._window is None:
            pygame.display.init()
            pygame.display.set_caption("truck-env")
            self._window = pygame.display.set_mode((self.width, self.height))
            self._clock = pygame.time.Clock()
        for event in pygame.event.get():
            if event.type == pygame.QUIT:
                self.close()
                self.is_open = False
                return False
        frame = np.asarray(frame, dtype=np.uint8)
        pixels = np.ascontiguousarray(frame.transpose(1, 0, 2))
        surface = pygame.surfarray.make_surface(pixels)
        if surface.get_size() != (self.width, self.height):
            surface = pygame.transform.scale(surface, (self.width, self.height))
        self._window.blit(surface, (0, 0))
        pygame.display.flip()
        if self.fps:
            self._clock.tick(self.fps)
        return True

    def close(self) -> None:
        """Close the window and quit pygame (safe to call more than once)."""
        if self._window is not None:
            self._pygame.display.quit()
            self._pygame.quit()
            self._window = None
            self._clock = None
