"""The telemetry overlay of `replay --video`: fork travel, shaft velocity and the valve states over
the last seconds, with a mark at each logged event, drawn straight into the video frame (numpy).

Text is rasterised by matplotlib's FreeType wrapper (`matplotlib.ft2font`), once per distinct string.
"""

from __future__ import annotations

import numpy as np

from forksim.metrics.events import flag, valve_states

#: Chosen: 4 s of history, long enough to see a hit, the fork's reply and the valves settle.
WINDOW_S = 4.0
PANEL_FRACTION = 0.36          # of the frame height, at the bottom
PANEL_ALPHA = 0.62
WHITE = np.array([255, 255, 255], dtype=np.float32)
TRAVEL_RGB = np.array([255, 214, 64], dtype=np.float32)
VELOCITY_RGB = np.array([90, 210, 255], dtype=np.float32)
FLAG_RGB = (np.array([255, 140, 40], dtype=np.float32), np.array([255, 60, 60], dtype=np.float32),
            np.array([200, 120, 255], dtype=np.float32))
EVENT_RGB = {"info": np.array([230, 230, 230], dtype=np.float32),
             "warning": np.array([255, 90, 90], dtype=np.float32),
             "error": np.array([255, 0, 0], dtype=np.float32)}


class TextCache:
    """Strings as alpha masks (float 0..1), rendered once each."""

    def __init__(self, size_px: float):
        from matplotlib import font_manager
        from matplotlib.ft2font import FT2Font

        self._font = FT2Font(font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans")))
        self._size = size_px
        self._cache: dict[str, np.ndarray] = {}

    def mask(self, text: str) -> np.ndarray:
        m = self._cache.get(text)
        if m is None:
            f = self._font
            f.set_size(self._size, 72)  # points at 72 dpi = pixels
            f.set_text(text, 0.0)
            f.draw_glyphs_to_bitmap()
            m = np.asarray(f.get_image(), dtype=np.float32) / 255.0
            self._cache[text] = m
        return m


def _blend(img: np.ndarray, y: int, x: int, alpha: np.ndarray, rgb: np.ndarray) -> None:
    h, w = alpha.shape
    y0, x0 = max(y, 0), max(x, 0)
    y1, x1 = min(y + h, img.shape[0]), min(x + w, img.shape[1])
    if y1 <= y0 or x1 <= x0:
        return
    a = alpha[y0 - y:y1 - y, x0 - x:x1 - x, None]
    region = img[y0:y1, x0:x1].astype(np.float32)
    img[y0:y1, x0:x1] = (region * (1 - a) + rgb * a).astype(np.uint8)


def _trace_mask(rows: np.ndarray, h: int) -> np.ndarray:
    """(h, w) mask of a polyline through one row per column, joined vertically between columns."""
    nxt = np.concatenate([rows[1:], rows[-1:]])
    lo, hi = np.minimum(rows, nxt), np.maximum(rows, nxt)
    r = np.arange(h)[:, None]
    return (r >= lo[None, :] - 1) & (r <= hi[None, :])


class Overlay:
    """Draws the telemetry panel for frame times t on frames of (height, width)."""

    def __init__(self, log, width: int, height: int, *, travel_max_m: float, split_m_s: float):
        fork = log.channel("/fork")
        self.t = np.asarray(fork["t_s"], dtype=np.float64)
        self.x_mm = np.asarray(fork["travel_m"], dtype=np.float64) * 1e3
        self.v = np.asarray(fork["rate_m_s"], dtype=np.float64)
        self.travel_max_mm = travel_max_m * 1e3
        self.split = split_m_s
        self.v_max = max(1.0, 1.1 * float(np.abs(self.v).max()) if self.v.size else 1.0)
        damper = log.channels.get("/damper", {})
        self.flag_t = np.asarray(damper.get("t_s", np.zeros(0)), dtype=np.float64)
        # a band per valve state: its flags, and an opening where it is more than half open
        flags, openings = valve_states(damper) if damper else ([], [])
        self.flags = [(k, flag(damper[k])) for k in flags + openings]
        bike = log.channels.get("/bike", {})
        self.speed = (np.asarray(bike["t_s"]), np.asarray(bike["speed_m_s"])) if "speed_m_s" in bike else None
        from forksim.metrics.events import severity

        self.events = [(e.t_s, e.kind, severity(e.kind)) for e in log.events]
        self.w, self.h = width, height
        self.panel_h = int(height * PANEL_FRACTION)
        self.text = TextCache(max(9.0, height / 32))
        self.small = TextCache(max(8.0, height / 40))
        self.margin = int(0.2 * width) if width >= 320 else 40  # left column: labels and values
        n_rows = 2 + max(len(self.flags), 1) * 0.5
        self.row_h = int((self.panel_h - 8) / n_rows)

    def _columns(self, t_now: float, t_data: np.ndarray, y: np.ndarray, n: int) -> np.ndarray:
        tc = t_now - WINDOW_S + (np.arange(n) + 1) * (WINDOW_S / n)
        out = np.interp(tc, t_data, y, left=np.nan, right=np.nan)
        out[tc > t_data[-1]] = np.nan
        return out

    def draw(self, img: np.ndarray, t_now: float) -> np.ndarray:
        """Draw the overlay for time t_now into img (uint8 RGB, modified and returned)."""
        h, w = self.h, self.w
        top = h - self.panel_h
        img[top:] = (img[top:].astype(np.float32) * (1 - PANEL_ALPHA)).astype(np.uint8)
        x0, pw = self.margin, w - self.margin - 6
        rows = []
        y = top + 4
        for name, lo, hi, color, data, t_data in (
                ("travel", 0.0, self.travel_max_mm, TRAVEL_RGB, self.x_mm, self.t),
                ("velocity", -self.v_max, self.v_max, VELOCITY_RGB, self.v, self.t)):
            rows.append((y, self.row_h))
            vals = self._columns(t_now, t_data, data, pw)
            ok = np.isfinite(vals)
            norm = np.clip((np.where(ok, vals, lo) - lo) / (hi - lo), 0, 1)
            pix = np.round((1 - norm) * (self.row_h - 1)).astype(int)
            # reference lines: full travel; zero and the high-speed split
            refs = [hi] if name == "travel" else [0.0, self.split, -self.split]
            for ref in refs:
                ry = y + int(round((1 - (ref - lo) / (hi - lo)) * (self.row_h - 1)))
                if top <= ry < h:
                    img[ry, x0:x0 + pw] = (img[ry, x0:x0 + pw] * 0.4 + 90).astype(np.uint8)
            mask = _trace_mask(pix, self.row_h) & ok[None, :]
            region = img[y:y + self.row_h, x0:x0 + pw]
            region[mask] = color.astype(np.uint8)
            y += self.row_h
        flag_h = max(int(self.row_h * 0.5), 6)
        for k, (name, on) in enumerate(self.flags):
            vals = self._columns(t_now, self.flag_t, on.astype(np.float64), pw)
            lit = np.isfinite(vals) & (vals > 0.5)
            band = img[y + 2:y + flag_h - 1, x0:x0 + pw]
            band[:, lit] = FLAG_RGB[k % len(FLAG_RGB)].astype(np.uint8)
            rows.append((y, flag_h))
            y += flag_h
        # event marks across the strips, the kind's initial above
        for te, kind, sev in self.events:
            if t_now - WINDOW_S < te <= t_now:
                cx = x0 + int((te - (t_now - WINDOW_S)) / WINDOW_S * pw) - 1
                img[top + 2:y, cx] = EVENT_RGB[sev].astype(np.uint8)
                _blend(img, top + 1, cx + 2, self.small.mask(kind[:1].upper()), EVENT_RGB[sev])
        self._labels(img, t_now, rows)
        return img

    def _labels(self, img, t_now: float, rows) -> None:
        i = int(np.clip(np.searchsorted(self.t, t_now), 0, self.t.size - 1))
        ty, vy = rows[0][0], rows[1][0]
        _blend(img, ty + 2, 6, self.text.mask(f"travel {self.x_mm[i]:5.1f} mm"), TRAVEL_RGB)
        _blend(img, vy + 2, 6, self.text.mask(f"shaft {self.v[i]:+5.2f} m/s"), VELOCITY_RGB)
        for k, (name, on) in enumerate(self.flags):
            fy, fh = rows[2 + k]
            j = int(np.clip(np.searchsorted(self.flag_t, t_now), 0, self.flag_t.size - 1))
            state = "ON" if on[j] else "off"
            _blend(img, fy, 6, self.small.mask(f"{name} {state}"), FLAG_RGB[k % len(FLAG_RGB)])
        head = f"t {t_now:6.2f} s"
        if self.speed is not None:
            j = int(np.clip(np.searchsorted(self.speed[0], t_now), 0, self.speed[0].size - 1))
            head += f"   {self.speed[1][j]:4.1f} m/s"
        _blend(img, 6, 8, self.text.mask(head), WHITE)
        _blend(img, self.h - self.panel_h - int(self.text._size * 1.5), self.w - 8 - 8 * len("last 4 s"),
               self.small.mask(f"last {WINDOW_S:g} s"), WHITE)
