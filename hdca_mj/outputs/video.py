"""Videos of couriers running errands: the top-down office beside an activation panel.

`record` runs 1-3 agents as couriers of one scene (`rollout.run_together`) and streams an MP4:
the `top` camera on the left (each courier leaving a trail in its colour), and on the right, in the manner of the paper's Figure 3, per
courier (in its colour, with its agent name) its intention and desire activations as horizontal
bars (-10..10 around a zero line), its current mode and the errands it has completed with
their times; the simulated time under the map.

Speed: one `mujoco.Renderer`, and a panel drawn with NumPy into the frame. Static parts are
drawn once; text is rasterised once per distinct string (PIL with matplotlib's DejaVu fonts)
and alpha-blitted; per frame only bars, mode, errand lists and the clock change. Frames go to
ffmpeg as they are made (`mediapy.VideoWriter`), so memory stays flat however long the run.

The video runs at real time: a frame every 1/fps simulated seconds (control steps are sampled;
an fps above the control rate repeats frames), then the final state for one second.

Size: over 500 lines: the recorder (rollout hooks, MuJoCo rendering), the side panel
(activations and done tasks drawn with NumPy), and the atomic, signal-safe encoder are one
pipeline sharing the frame buffers; each part is a section of its own.
"""
from __future__ import annotations

import copy
import tempfile
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

import hdca_mj  # noqa: F401  (MUJOCO_GL default before mujoco is imported)
from hdca_mj.util.atomic import OutputError, atomic_path
from hdca_mj.util.schema import is_finite_real

COURIER_RGB = ((217, 26, 26), (26, 64, 230), (26, 179, 38))   # courier0 red, 1 blue, 2 green
_BG = (246, 246, 244)
_INK = (25, 25, 25)
_GREY = (120, 120, 120)
_TRACK = (224, 224, 222)
_ACT_MAX = 10.0
# Finer plane grids than this only cost software-rendering time (no shadows, no lighting
# detail worth it from a top-down orthographic camera).
_PLANE_GRID_M = 1.0


# --------------------------------------------------------------------------------- validation
MAX_SIZE = 3840  # pixels (4K): larger frames exceed what the offscreen buffer is meant for


def _check_size(width: Any, height: Any) -> tuple[int, int]:
    for name, v in (("width", width), ("height", height)):
        if (not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v % 2
                or not 64 <= v <= MAX_SIZE):
            raise ValueError(f"video {name} {v!r}: valid range is an even whole number of "
                             f"pixels, 64..{MAX_SIZE}")
    if width < height:
        raise ValueError(f"video size {width}x{height}: width must be >= height (the panel "
                         "sits beside the map)")
    return int(width), int(height)


def check_options(fps: Any, width: Any, height: Any) -> None:
    """Raises ValueError (one line) for a frame size or rate `record` would refuse."""
    _check_size(width, height)
    _check_fps(fps)


def _check_fps(fps: Any) -> float:
    if not is_finite_real(fps) or not 1 <= fps <= 120:
        raise ValueError(f"video fps {fps!r}: valid range is 1..120 frames per second")
    return float(fps)


def _ensure_ffmpeg() -> None:
    import mediapy
    if not mediapy.video_is_available():
        import imageio_ffmpeg
        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())


# --------------------------------------------------------------------------------- text
class _Text:
    """Rasterises strings once (PIL + DejaVu) into alpha masks and blits them into images."""

    def __init__(self):
        from matplotlib import font_manager
        from PIL import ImageFont
        self._ImageFont = ImageFont
        self._paths = {
            False: font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans")),
            True: font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans",
                                                                    weight="bold")),
        }
        self._fonts: dict = {}
        self._cache: dict = {}

    def _font(self, size: int, bold: bool):
        key = (size, bold)
        if key not in self._fonts:
            self._fonts[key] = self._ImageFont.truetype(self._paths[bold], size)
        return self._fonts[key]

    def mask(self, text: str, size: int, bold: bool = False) -> np.ndarray:
        """(h, w) float32 alpha in [0, 1]; h is the font's full line height (baseline-stable)."""
        key = (text, size, bold)
        m = self._cache.get(key)
        if m is None:
            from PIL import Image, ImageDraw
            font = self._font(size, bold)
            ascent, descent = font.getmetrics()
            w = max(1, int(np.ceil(font.getlength(text))) + 1)
            img = Image.new("L", (w, ascent + descent), 0)
            ImageDraw.Draw(img).text((0, 0), text, fill=255, font=font)
            m = np.asarray(img, dtype=np.float32)[..., None] * (1.0 / 255.0)
            if len(self._cache) > 4000:       # clock strings: keep the cache bounded
                self._cache.clear()
            self._cache[key] = m
        return m

    def width(self, text: str, size: int, bold: bool = False) -> int:
        return self.mask(text, size, bold).shape[1]

    def draw(self, img: np.ndarray, x: int, y: int, text: str, size: int,
             color=_INK, bold: bool = False, align: str = "left", max_width: int | None = None
             ) -> int:
        """Blends `text` into img (H, W, 3 uint8) with its top-left at (x, y); returns width."""
        m = self.mask(text, size, bold)
        h, w = m.shape[:2]
        if max_width is not None and w > max_width:
            m, w = m[:, :max_width], max_width
        if align == "right":
            x -= w
        elif align == "center":
            x -= w // 2
        H, W = img.shape[:2]
        x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, W), min(y + h, H)
        if x1 <= x0 or y1 <= y0:
            return w
        a = m[y0 - y:y1 - y, x0 - x:x1 - x]
        region = img[y0:y1, x0:x1]
        col = np.asarray(color, dtype=np.float32)
        region[...] = (region + a * (col - region)).astype(np.uint8)
        return w


# --------------------------------------------------------------------------------- panel
def _fmt_time(t: float) -> str:
    return f"{t:.1f}s"


class _Panel:
    """The frame layout and its drawing: map square on the left, courier panel on the right."""

    def __init__(self, width: int, height: int, agents: Sequence[Any], domain):
        self.W, self.H = width, height
        s = min(height / 480.0, width / 640.0)
        self.s = s
        # The map: a square on the left; the panel gets the rest (>= ~40% of the width).
        side = min(height, int(round(width * 0.6)))
        self.map_side = side - side % 2
        self.px = self.map_side                       # panel left edge
        self.pw = width - self.px
        self.text = _Text()
        self.fs = max(6, int(round(10 * s)))            # body font size, px
        self.fs_small = max(5, int(round(9 * s)))
        self.fs_head = max(7, int(round(12 * s)))
        self.fs_clock = max(8, int(round(22 * s)))
        self.tasks = tuple(domain.tasks)
        self.desires = tuple(domain.desires)
        self.n = len(agents)
        self.names = [a.kind.name for a in agents]
        self._layout()
        self.static = np.empty((height, width, 3), dtype=np.uint8)
        self._draw_static()

    def _layout(self):
        s, pad = self.s, max(2, int(round(6 * self.s)))
        self.pad = pad
        self.block_h = self.H // self.n
        self.head_h = self.text.mask("Ag", self.fs_head, True).shape[0] + max(1, int(2 * s))
        self.sub_h = self.text.mask("Ag", self.fs_small).shape[0]
        self.row_h = max(5, int(round(13 * s)))
        self.bar_h = max(3, self.row_h - max(2, int(round(3 * s))))
        self.col_w = (self.pw - 3 * pad) // 2
        self.col_x = (self.px + pad, self.px + 2 * pad + self.col_w)
        self.done_row_h = self.text.mask("Ag", self.fs_small).shape[0]

    def _block_y(self, k: int) -> int:
        return k * self.block_h

    def _bars_y(self, k: int) -> int:
        return self._block_y(k) + self.pad + self.head_h + self.sub_h

    def _done_y(self, k: int) -> int:
        rows = max(len(self.tasks), len(self.desires))
        return self._bars_y(k) + rows * self.row_h + max(1, int(round(3 * self.s)))

    def _draw_static(self):
        img, T = self.static, self.text
        img[:] = _BG
        # Under the map: the clock strip (legend drawn once).
        strip_y = self.map_side
        if self.H - strip_y > 0:
            img[strip_y:, :self.px] = (236, 236, 233)
        img[:, self.px:self.px + max(1, int(self.s))] = (200, 200, 196)   # divider
        for k, name in enumerate(self.names):
            y0 = self._block_y(k)
            col = COURIER_RGB[k]
            if k:
                img[y0, self.px:] = (200, 200, 196)
            sw = max(4, int(round(10 * self.s)))
            yh = y0 + self.pad
            img[yh + 1:yh + 1 + sw, self.px + self.pad:self.px + self.pad + sw] = col
            x = self.px + 2 * self.pad + sw
            x += T.draw(img, x, yh - max(1, int(2 * self.s)), name, self.fs_head, col, bold=True)
            T.draw(img, x + self.pad, yh, f"courier{k}", self.fs_small, _GREY)
            # Column titles and bar tracks with zero lines.
            yb = self._bars_y(k)
            for c, (title, labels) in enumerate((("intentions", self.tasks),
                                                 ("desires", self.desires))):
                x0 = self.col_x[c]
                T.draw(img, x0, yb - self.sub_h, title, self.fs_small, _GREY)
                for i, _ in enumerate(labels):
                    y = yb + i * self.row_h
                    img[y:y + self.bar_h, x0:x0 + self.col_w] = _TRACK
                    zx = x0 + self.col_w // 2
                    img[y:y + self.bar_h, zx] = _GREY
        # Scale ticks, once, at the bottom of the last block's first column.
        if self.H - self.map_side > 0:
            T.draw(img, self.pad, self.map_side + self.pad, "simulated time",
                   self.fs_small, _GREY)
            T.draw(img, self.pad, self.H - self.pad - self.sub_h,
                   "bars: activation -10 .. 0 .. +10", self.fs_small, _GREY)

    def draw(self, frame: np.ndarray, sim_time: float, agents: Sequence[Any]) -> None:
        """Draws the panel for this moment into frame (H, W, 3); the map part is left alone."""
        from hdca_mj.agent.automaton import mode_name
        px, T = self.px, self.text
        np.copyto(frame[:, px:], self.static[:, px:])
        np.copyto(frame[self.map_side:, :px], self.static[self.map_side:, :px])
        if self.H - self.map_side > 0:
            y = self.map_side + self.pad + self.sub_h
            T.draw(frame, self.pad, y, f"t = {sim_time:6.2f} s", self.fs_clock, _INK,
                   bold=True)
        half = self.col_w / 2.0
        for k, a in enumerate(agents):
            col = COURIER_RGB[k]
            light = tuple(int(0.45 * c + 0.55 * 255) for c in col)
            y0 = self._block_y(k) + self.pad
            # Mode, right-aligned on the header line.
            mode = mode_name(self.tasks, a.mode)
            label = ("finished" if a.finished else
                     "start" if a.mode is None else f"-> {mode}")
            T.draw(frame, self.W - self.pad, y0, label, self.fs, _INK, bold=a.finished,
                   align="right")
            yb = self._bars_y(k)
            for c, (values, labels) in enumerate(((a.state.intentions, self.tasks),
                                                  (a.state.desires, self.desires))):
                x0 = self.col_x[c]
                zx = x0 + self.col_w // 2
                top = int(np.argmax(values)) if c == 0 and not a.finished else -1
                for i, v in enumerate(np.clip(np.asarray(values, dtype=float), -_ACT_MAX,
                                              _ACT_MAX).tolist()):
                    y = yb + i * self.row_h
                    L = int(round(abs(v) / _ACT_MAX * half))
                    fill = col if i == top else light
                    if v >= 0:
                        frame[y:y + self.bar_h, zx:zx + L] = fill
                    else:
                        frame[y:y + self.bar_h, zx - L:zx] = fill
                    frame[y:y + self.bar_h, zx] = _INK
                    ty = y + (self.bar_h - T.mask("Ag", self.fs_small).shape[0]) // 2
                    T.draw(frame, x0 + 1, ty, labels[i], self.fs_small, _INK,
                           bold=(i == top), max_width=self.col_w - 2)
            # Completed errands with their times, two columns.
            yd = self._done_y(k)
            done = getattr(a, "completed", [])
            items = [f"{n} {_fmt_time(t)}" for n, t in done]
            T.draw(frame, self.col_x[0], yd, "done:" if items else "done: -", self.fs_small,
                   _GREY)
            yd += self.done_row_h
            # Any number of tasks fits: when the rows left hold fewer than the tasks done,
            # the first entry counts the earlier ones and the latest are listed.
            rows = max(0, (self._block_y(k) + self.block_h - yd) // self.done_row_h)
            capacity = 2 * rows
            if len(items) > capacity > 0:
                hidden = len(items) - (capacity - 1)
                items = [f"+{hidden} earlier"] + items[hidden:]
            for j, item in enumerate(items[:capacity]):
                c, r = j % 2, j // 2
                y = yd + r * self.done_row_h
                T.draw(frame, self.col_x[c], y, item, self.fs_small, col,
                       max_width=self.col_w)


# --------------------------------------------------------------------------------- map overlay
class _MapOverlay:
    """Courier trails, target labels and courier rings/tags over the top view (NumPy only).

    World (x, y) to pixels comes from the fixed orthographic camera (its pose and extent),
    so no office geometry is assumed. Without an orthographic camera nothing is drawn.
    """

    def __init__(self, model, data, camera, side, text: _Text, scale: float):
        import mujoco
        self.side, self.text, self.s = side, text, scale
        self.ok = int(model.cam_projection[camera]) == int(mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC)
        self.cam_pos = data.cam_xpos[camera].copy()
        mat = data.cam_xmat[camera].reshape(3, 3)
        self.ax_x, self.ax_y = mat[:, 0].copy(), mat[:, 1].copy()
        self.extent = float(model.cam_fovy[camera])          # metres (orthographic)
        self.fs = max(6, int(round(9 * scale)))
        # One ring per courier, concentric radii: couriers on the same spot all stay visible.
        r0, dr = max(4, int(round(9 * scale))), max(2, int(round(4 * scale)))
        self.ring_r = r0 + 2 * dr + 2
        R = self.ring_r
        yy, xx = np.mgrid[-R:R + 1, -R:R + 1]
        d = np.sqrt(xx ** 2 + yy ** 2)
        width = max(1.0, 1.3 * scale)
        self.rings = [np.clip(1.0 - np.abs(d - (r0 + k * dr)) / width, 0, 1)[..., None]
                      .astype(np.float32) for k in range(3)]
        # Trails: per courier the flat pixel indices it has passed over, drawn in its colour,
        # each courier's line shifted by TRAIL_OFFSET px (diagonally) so that a shared path
        # shows as parallel lines and a parting as lines that separate.
        self.trail_w = max(2, int(round(2 * scale)))
        self.trail_offset = self.trail_w + max(1, int(round(scale)))
        self.trail_idx = [np.zeros(0, dtype=np.intp) for _ in range(3)]
        self.trail_seen = [np.zeros(side * side, dtype=bool) for _ in range(3)]
        self.trail_last = [None, None, None]

    def to_px(self, xy) -> np.ndarray:
        p = np.c_[np.asarray(xy, dtype=float).reshape(-1, 2), np.zeros(len(np.reshape(xy, (-1, 2))))]
        rel = p - self.cam_pos
        u = self.side / 2 + rel @ self.ax_x / self.extent * self.side
        v = self.side / 2 - rel @ self.ax_y / self.extent * self.side
        return np.c_[u, v]

    def draw_static(self, img: np.ndarray, targets, target_xy) -> None:
        """Places the target labels once (pixel boxes); `draw` blits them every frame.
        `targets`: the labels (the world manifest's `label` of each target)."""
        self.jobs = []
        if not self.ok:
            return
        uv = self.to_px(target_xy)
        for name, (u, v) in zip(targets, uv):
            label = name
            m = self.text.mask(label, self.fs, True)
            h, w = m.shape[:2]
            # Put the label towards the map centre from the target, clamped inside the map.
            dx = 1 if u < self.side / 2 else -1
            x = int(u + dx * 6 * self.s) - (0 if dx > 0 else w)
            y = int(v - h / 2)
            x = min(max(x, 1), self.side - w - 1)
            y = min(max(y, 1), self.side - h - 1)
            self.jobs.append((label, x, y, w, h, int(u), int(v)))

    def _extend_trail(self, k: int, u: float, v: float, n: int) -> None:
        shift = (k - (n - 1) / 2.0) * self.trail_offset
        u, v = u + shift, v + shift
        last = self.trail_last[k]
        self.trail_last[k] = (u, v)
        if last is None:
            return
        steps = int(np.ceil(max(abs(u - last[0]), abs(v - last[1])))) + 1
        s = np.linspace(0.0, 1.0, steps)
        us = np.rint(last[0] + s * (u - last[0])).astype(np.intp)
        vs = np.rint(last[1] + s * (v - last[1])).astype(np.intp)
        w = self.trail_w
        us = (us[:, None, None] + np.arange(w)[None, :, None]).ravel()
        vs = (vs[:, None, None] + np.arange(w)[None, None, :]).ravel()
        ok = (us >= 0) & (us < self.side) & (vs >= 0) & (vs < self.side)
        # Only pixels not yet on the trail are kept: the trail is at most the map's pixels,
        # however long the video (its memory stays flat).
        idx = np.unique(vs[ok] * self.side + us[ok])
        idx = idx[~self.trail_seen[k][idx]]
        self.trail_seen[k][idx] = True
        self.trail_idx[k] = np.concatenate([self.trail_idx[k], idx])

    def draw_events(self, img: np.ndarray, labels) -> None:
        """World events (`events.World.labels`): a red tag at each (x, y, text)."""
        for x, y, label in labels:
            (u, v), = self.to_px([(x, y)])
            m = self.text.mask(label, self.fs, True)
            h, w = m.shape[:2]
            tx = min(max(int(u - w / 2), 1), self.side - w - 2)
            ty = min(max(int(v - h - 4 * self.s), 1), self.side - h - 1)     # above it
            img[ty:ty + h, tx - 1:tx + w + 1] = (255, 235, 235)
            self.text.draw(img, tx, ty, label, self.fs, (200, 0, 0), bold=True)

    def draw(self, img: np.ndarray, poses, names) -> None:
        if not self.ok:
            return
        uv = self.to_px(poses[:, :2])
        flat = img.reshape(-1, 3)
        for k, (u, v) in enumerate(uv):
            self._extend_trail(k, u, v, len(uv))
        for k in range(len(uv)):
            flat[self.trail_idx[k]] = COURIER_RGB[k]
        for label, x, y, w, h, u, v in self.jobs:
            img[y:y + h, x - 1:x + w + 1] = (255, 255, 240)
            self.text.draw(img, x, y, label, self.fs, (60, 40, 10), bold=True)
            r = max(2, int(round(3 * self.s)))
            img[max(v - r, 0):v + r + 1, max(u - r, 0):u + r + 1] = (255, 215, 0)
        R = self.ring_r
        for k, (u, v) in enumerate(uv):
            col = np.asarray(COURIER_RGB[k], dtype=np.float32)
            u, v = int(round(u)), int(round(v))
            x0, y0 = u - R, v - R
            if x0 < 0 or y0 < 0 or x0 + 2 * R + 1 > self.side or y0 + 2 * R + 1 > self.side:
                continue
            region = img[y0:y0 + 2 * R + 1, x0:x0 + 2 * R + 1]
            region[...] = (region + self.rings[k] * (col - region)).astype(np.uint8)
            # Name tag: above-right for courier 0, right for 1, below-right for 2.
            m = self.text.mask(names[k], self.fs, True)
            tx = u + R
            ty = v - R + k * m.shape[0]
            ty = min(max(ty, 0), self.side - m.shape[0])
            tx = min(tx, self.side - m.shape[1] - 1)
            img[ty:ty + m.shape[0], tx - 1:tx + m.shape[1] + 1] = (255, 255, 255)
            self.text.draw(img, tx, ty, names[k], self.fs, COURIER_RGB[k], bold=True)


# --------------------------------------------------------------------------------- recording
def _flatten_plane_textures(model) -> None:
    """Draws textured planes (the checker floor) in their texture's mean colour instead.

    Texture sampling of the full-frame floor is a third of the software render time; a flat
    floor of the same mean colour reads the same from the top camera.
    """
    import mujoco
    for g in np.nonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)[0]:
        mat = int(model.geom_matid[g])
        if mat < 0:
            continue
        tex = int(model.mat_texid[mat].max())
        if tex < 0:
            continue
        adr, h, w, nc = (int(model.tex_adr[tex]), int(model.tex_height[tex]),
                         int(model.tex_width[tex]), int(model.tex_nchannel[tex]))
        pixels = model.tex_data[adr:adr + h * w * nc].reshape(-1, nc)[:, :3]
        mean = pixels.astype(float).mean(axis=0) / 255.0
        model.mat_rgba[mat, :3] = model.mat_rgba[mat, :3] * mean
        model.mat_texid[mat] = -1


class _Recorder:
    """The on_step callback of a rollout: samples control steps into frames and writes them."""

    def __init__(self, writer, width, height, fps, domain, time_limit):
        self.writer, self.W, self.H, self.fps = writer, width, height, fps
        self.domain = domain
        self.frame = np.empty((height, width, 3), dtype=np.uint8)
        self.renderer = None
        self.panel = None
        self.next_index = 0
        self.frames = 0
        self.t_render = self.t_panel = self.t_encode = 0.0
        self.last = None

    def _setup(self, env, agents):
        import mujoco
        physics = env.physics
        self.panel = _Panel(self.W, self.H, agents, self.domain)
        side = self.panel.map_side
        # A private copy of the model for drawing only (physics never sees it): a coarse plane
        # grid (a fine one costs ~25 ms a frame in software GL) and a big enough offscreen buffer.
        model = copy.copy(physics.model.ptr)
        planes = model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE
        model.geom_size[planes, 2] = np.maximum(model.geom_size[planes, 2], _PLANE_GRID_M)
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), side)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), side)
        model.vis.quality.shadowsize = 0
        model.vis.quality.offsamples = 0
        # Cylinders (wheels, halos, pips) are a few pixels wide from the top: 12 slices
        # look round and cost less than the default 28.
        model.vis.quality.numslices = min(int(model.vis.quality.numslices), 12)
        model.vis.quality.numstacks = min(int(model.vis.quality.numstacks), 6)
        _flatten_plane_textures(model)
        self.renderer = mujoco.Renderer(model, side, side)
        flags = self.renderer.scene.flags
        for f in ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_SKYBOX", "mjRND_FOG",
                  "mjRND_HAZE"):
            flags[getattr(mujoco.mjtRndFlag, f)] = 0
        self.camera = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "top")
        if self.camera < 0:
            raise ValueError("office model has no camera 'top'")
        self.option = mujoco.MjvOption()
        self.data = physics.data.ptr
        self.map_buf = np.empty((side, side, 3), dtype=np.uint8)
        self.physics = physics
        self.overlay = _MapOverlay(model, physics.data.ptr, self.camera, side,
                                   self.panel.text, self.panel.s)
        self.overlay.draw_static(self.map_buf, physics.world.labels, physics.target_positions())
        self.world = getattr(env.task, "_world", None)
        self.target_xy = physics.target_positions()

    def _make_frame(self, t, agents):
        c0 = time.perf_counter()
        self.renderer.update_scene(self.data, camera=self.camera, scene_option=self.option)
        self.renderer.render(out=self.map_buf)
        self.overlay.draw(self.map_buf, self.physics.courier_poses(), self.panel.names)
        if self.world is not None:                 # world events: what stands, what refuses
            self.overlay.draw_events(self.map_buf, self.world.labels(t, self.target_xy))
        side = self.panel.map_side
        self.frame[:side, :side] = self.map_buf
        c1 = time.perf_counter()
        self.panel.draw(self.frame, t, agents)
        c2 = time.perf_counter()
        self.t_render += c1 - c0
        self.t_panel += c2 - c1

    def _write(self, repeat=1):
        c0 = time.perf_counter()
        for _ in range(repeat):
            self.writer.add_image(self.frame)
        self.frames += repeat
        self.t_encode += time.perf_counter() - c0

    def __call__(self, env, timestep, agents):
        if self.renderer is None:
            self._setup(env, agents)
        t = float(timestep.observation["time"][0])
        self.last = (t, agents)
        due = 0
        while self.next_index / self.fps <= t + 1e-9:
            due += 1
            self.next_index += 1
        if due:
            self._make_frame(t, agents)
            self._write(due)

    def finish(self):
        """The final state, for one second."""
        if self.last is None:
            return
        t, agents = self.last
        self._make_frame(t, agents)
        self._write(int(round(self.fps)))

    def close(self):
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None


def record_with_stats(domain, agent_kinds, start, path, learned, time_limit, fps, width,
                      height, seed, world=None, events=None):
    """`record`, also returning the recording's statistics (frames, the time spent
    rendering, drawing the panel and encoding: what `hdca bench` measures)."""
    import mediapy

    from hdca_mj import rollout
    from hdca_mj.rollout import start_yaw

    width, height = _check_size(width, height)
    fps = _check_fps(fps)
    agent_kinds = list(agent_kinds)
    if not 1 <= len(agent_kinds) <= 3:
        raise ValueError(f"agent_kinds {agent_kinds!r}: one to three agent kinds")
    for name in agent_kinds:
        domain.agent(name)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _ensure_ffmpeg()
    recorder = None
    t0 = time.perf_counter()
    with atomic_path(path, suffix=".tmp.mp4") as tmp:
        try:
            with mediapy.VideoWriter(tmp, shape=(height, width), fps=fps, codec="h264",
                                     crf=23, ffmpeg_args=["-preset", "veryfast"]) as writer:
                recorder = _Recorder(writer, width, height, fps, domain, time_limit)
                try:
                    results = rollout.run_together(domain, agent_kinds, start,
                                                   learned=learned, time_limit=time_limit,
                                                   on_step=recorder, start_yaw=start_yaw(seed),
                                                   world=world, events=events)
                    recorder.finish()
                finally:
                    recorder.close()
                c0 = time.perf_counter()
        except (RuntimeError, BrokenPipeError) as e:
            # Ctrl-C reaches ffmpeg too, so the writer's close fails while an interrupt is
            # under way: the interrupt is what happened. Otherwise ffmpeg failed to write.
            if isinstance(e.__context__, BaseException) and not isinstance(e.__context__,
                                                                             Exception):
                raise e.__context__ from None
            detail = str(e).split(": ", 1)[-1].strip().splitlines()
            raise OutputError(path, f"ffmpeg failed ({detail[-1] if detail else type(e).__name__})"
                              ) from None
        recorder.t_encode += time.perf_counter() - c0          # ffmpeg's flush at close
    stats = {"frames": recorder.frames, "total_s": time.perf_counter() - t0,
             "render_s": recorder.t_render, "panel_s": recorder.t_panel,
             "encode_s": recorder.t_encode}
    return results, stats


def record(domain, agent_kinds: list[str], start, path, learned: Mapping | None = None,
           time_limit: float = 150.0, fps: float = 20, width: int = 640, height: int = 480,
           seed: int = 0, world=None, events=None) -> list:
    """Runs `agent_kinds` (1-3) as couriers of one scene from `start` (in `world`; default
    the office) and writes an MP4.

    Args:
      domain: the loaded domain.
      agent_kinds: agent kind names, courier order (courier0 red, courier1 blue, courier2 green).
      start: an intersection name or an (x, y) hallway point (several couriers are placed
        apart near it), or a list of one per courier.
      path: the MP4 to write (atomically: a temp file in the same folder, then os.replace).
      learned: learned coefficients (AH, ABI, AL need them).
      time_limit: simulated seconds before a run times out.
      fps: video frames per simulated second (the video runs at real time).
      width, height: even pixel sizes, width >= height (map square left, panel right).
      seed: sets the start heading (`hdca_mj.harness.testing.start_yaw(seed)`).
      events: world events of the scene (`hdca_mj.suite.events`), drawn on the map.

    Returns the runs' `RunResult`s, courier order. Bad sizes or fps raise ValueError.
    """
    results, _ = record_with_stats(domain, agent_kinds, start, path, learned, time_limit, fps, width,
                         height, seed, world, events)
    return results


def measure_fps(width: int = 640, height: int = 480, seconds: float = 10.0) -> dict:
    """Throughput of `record` for a three-agent (AR, ANR, ANR) video of `seconds` simulated s.

    Returns video_fps (frames per wall-clock second, end to end: simulation, render, panel,
    encode), render_ms / panel_ms / encode_ms (mean per frame; encode is the time spent
    handing frames to ffmpeg plus its final flush), sim_ms (the rest, per frame), frames.
    """
    from hdca_mj.agent.domain import load_domain
    domain = load_domain()
    with tempfile.TemporaryDirectory() as d:
        from hdca_mj.suite.world import load_world
        _, st = record_with_stats(domain, ["AR", "ANR", "ANR"], load_world().showcase_start,
                        Path(d) / "fps.mp4", None,
                        float(seconds), 20, width, height, 0)
    n = max(1, st["frames"])
    rendered = n - 20 + 1       # the one-second hold writes one rendered frame 20 times
    other = st["total_s"] - st["render_s"] - st["panel_s"] - st["encode_s"]
    return {"video_fps": n / st["total_s"], "frames": n,
            "render_ms": 1e3 * st["render_s"] / rendered,
            "panel_ms": 1e3 * st["panel_s"] / rendered,
            "encode_ms": 1e3 * st["encode_s"] / n,
            "sim_ms": 1e3 * other / n}
