"""Headless video of a ride from its log alone (`forksim replay --video`), like on-bike footage
with a telemetry overlay.

The log carries the compiled model (attachment model.mjb), the terrain profile (terrain.npz) and
body poses (`/tf`, at the writer's pose rate). Each video frame interpolates the poses to the frame
time (linear in position, normalised-linear in the quaternion), places every body and geom
directly in mjData (no physics, no kinematics pass: the logged poses are the truth) and renders
with mujoco.Renderer. The camera chases the bike from behind and to its right, looking along the
course, so the terrain ahead shows: the trail drawn as boxes along the profile (striped every
metre so speed reads; steep faces in rock grey), grass either side, a sky behind (painted where
nothing was drawn). Below, `forksim.replay.overlay` draws fork travel, shaft velocity,
the valve flags and a mark at each event over the last seconds. The OpenGL backend is the
caller's: `forksim replay` sets MUJOCO_GL=egl (osmesa also works) before MuJoCo is imported.
Frames go to an H.264 MP4 through the ffmpeg binary that imageio-ffmpeg ships.
"""

from __future__ import annotations

import io
import math
import os
import pathlib

import mujoco
import numpy as np

from forksim import outputs
from forksim.errors import LogError
from forksim.bike.logscene import model_from_bytes
from forksim.log.recover import missing_attachment
from forksim.log.writer import MODEL_ATTACHMENT, TERRAIN_ATTACHMENT
from forksim.progress import bar as progress_bar

TRAIL_RGBA = (np.array([0.55, 0.42, 0.28, 1.0], dtype=np.float32),   # dirt, alternate metres
              np.array([0.47, 0.35, 0.23, 1.0], dtype=np.float32))
ROCK_RGBA = np.array([0.62, 0.60, 0.56, 1.0], dtype=np.float32)      # faces steeper than STEEP
GRASS_RGBA = (np.array([0.30, 0.50, 0.22, 1.0], dtype=np.float32),
              np.array([0.27, 0.45, 0.20, 1.0], dtype=np.float32))
SKY_TOP = np.array([70, 120, 200], dtype=np.float32)
SKY_HORIZON = np.array([190, 215, 240], dtype=np.float32)
STEEP = 0.35                 # |dz/dx| above which a face is drawn as rock
BEHIND_M, AHEAD_M = 6.0, 30.0  # trail drawn this far behind and ahead of the bike
TRAIL_DX_M = 0.05            # display resolution of the profile
TRAIL_WIDTH_M = 2.0
GRASS_DX_M = 0.5
GRASS_WIDTH_M = 40.0
#: Chosen: a chase camera 7.5 m out, 20 deg off straight behind (on the bike's right), 13 deg down,
#: looking at a point 1.5 m ahead of and 0.6 m below the frame: the bike sits above the overlay and
#: the course ahead fills the rest.
CAMERA_DISTANCE_M, CAMERA_AZIMUTH_DEG, CAMERA_ELEVATION_DEG = 7.5, 20.0, -13.0
LOOK_AHEAD_M, LOOK_BELOW_M = 1.5, 0.6


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) in MuJoCo's w, x, y, z order."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def interpolate_poses(t_s: np.ndarray, pos: np.ndarray, quat: np.ndarray, t: float):
    """Body positions (n, 3) and unit quaternions (n, 4) at time t from logged samples."""
    i = int(np.clip(np.searchsorted(t_s, t) - 1, 0, len(t_s) - 1))
    j = min(i + 1, len(t_s) - 1)
    a = 0.0 if j == i else float(np.clip((t - t_s[i]) / (t_s[j] - t_s[i]), 0.0, 1.0))
    q1 = quat[j] * np.sign(np.sum(quat[i] * quat[j], axis=-1, keepdims=True) + 1e-300)  # shortest arc
    q = (1 - a) * quat[i] + a * q1
    return (1 - a) * pos[i] + a * pos[j], q / np.linalg.norm(q, axis=-1, keepdims=True)


class PosePlayer:
    """Puts logged body poses into an mjData so mujoco.Renderer draws them.

    Bodies that were not logged ride along rigidly with their nearest logged
    ancestor, at their relative pose in the model's reference configuration
    (qpos0); bodies with no logged ancestor stay where qpos0 puts them.
    """

    def __init__(self, model, body_names):
        self.model = model
        self.data = mujoco.MjData(model)
        mujoco.mj_forward(model, self.data)
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in body_names]
        self.cols = np.array([k for k, b in enumerate(ids) if b > 0], dtype=int)
        self.bodies = np.array([ids[k] for k in self.cols], dtype=int)
        if self.bodies.size == 0:
            raise LogError(f"none of the logged bodies {tuple(body_names)} is in the logged model")
        x0 = self.data.xpos.copy()
        r0 = self.data.xmat.reshape(-1, 3, 3).copy()
        logged = set(self.bodies.tolist())
        moving = set(logged)
        self.followers = []  # (body, parent, relative position, relative rotation), parents first
        for b in range(1, model.nbody):  # MuJoCo orders bodies parents-first
            parent = int(model.body_parentid[b])
            if b not in logged and parent in moving:
                rel_r = r0[parent].T @ r0[b]
                rel_p = r0[parent].T @ (x0[b] - x0[parent])
                self.followers.append((b, parent, rel_p, rel_r))
                moving.add(b)
        self.x = x0
        self.r = r0
        self.geom_body = model.geom_bodyid.copy()
        self.geom_pos = model.geom_pos.copy()
        self.geom_rot = quat_to_mat(model.geom_quat.copy())

    def set(self, pos: np.ndarray, quat: np.ndarray) -> None:
        x, r = self.x, self.r
        x[self.bodies] = pos[self.cols]
        r[self.bodies] = quat_to_mat(quat[self.cols])
        for b, parent, rel_p, rel_r in self.followers:
            r[b] = r[parent] @ rel_r
            x[b] = x[parent] + r[parent] @ rel_p
        d = self.data
        d.xpos[:] = x
        d.xmat[:] = r.reshape(-1, 9)
        rb = r[self.geom_body]
        d.geom_xpos[:] = x[self.geom_body] + np.einsum("nij,nj->ni", rb, self.geom_pos)
        d.geom_xmat[:] = (rb @ self.geom_rot).reshape(-1, 9)


def _box(scene, size, centre, mat, rgba) -> bool:
    if scene.ngeom >= scene.maxgeom:
        return False
    mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_BOX, np.asarray(size, dtype=np.float64),
                        np.asarray(centre, dtype=np.float64), mat.reshape(-1), rgba)
    scene.ngeom += 1
    return True


def _strip(scene, xs, zs, width, thick, colour) -> None:
    """Boxes along the profile (x, z) sampled at xs, each its slope's length, `colour(k, x, slope)`."""
    for k, (x0, x1, z0, z1) in enumerate(zip(xs[:-1], xs[1:], zs[:-1], zs[1:])):
        length = float(np.hypot(x1 - x0, z1 - z0))
        slope = (z1 - z0) / (x1 - x0)
        ang = float(np.arctan(slope))
        c, s = np.cos(ang), np.sin(ang)
        mat = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])  # rotation about y: box x along the slope
        centre = np.array([(x0 + x1) / 2, 0.0, (z0 + z1) / 2]) - thick * mat[:, 2]
        if not _box(scene, (length / 2, width / 2, thick), centre, mat, colour(x0, slope)):
            return


def add_course(scene, x_m: np.ndarray, z_m: np.ndarray, bike_x: float) -> None:
    """The trail from BEHIND_M behind to AHEAD_M ahead of bike_x, with grass either side."""
    if x_m.size < 2:
        return
    lo, hi = max(x_m[0], bike_x - BEHIND_M), min(x_m[-1], bike_x + AHEAD_M)
    if hi - lo < 2 * TRAIL_DX_M:
        return
    xs = np.arange(np.floor(lo / TRAIL_DX_M) * TRAIL_DX_M, hi, TRAIL_DX_M)
    xs = xs[xs >= x_m[0]]
    zs = np.interp(xs, x_m, z_m)
    _strip(scene, xs, zs, TRAIL_WIDTH_M, 0.03,
           lambda x, slope: ROCK_RGBA if abs(slope) > STEEP else TRAIL_RGBA[int(np.floor(x)) % 2])
    xg = np.arange(np.floor(lo / GRASS_DX_M) * GRASS_DX_M, hi + GRASS_DX_M, GRASS_DX_M)
    zg = np.interp(xg, x_m, z_m) - 0.04  # just under the trail's surface
    for side in (-1.0, 1.0):
        n0 = scene.ngeom
        _strip(scene, xg, zg, GRASS_WIDTH_M, 0.05, lambda x, slope: GRASS_RGBA[int(np.floor(x / 2)) % 2])
        for g in range(n0, scene.ngeom):  # shift the strip sideways, clear of the trail
            scene.geoms[g].pos[1] += side * (GRASS_WIDTH_M + TRAIL_WIDTH_M) / 2


def _ffmpeg_writer(path: pathlib.Path, width: int, height: int, fps: float):
    from forksim import extras

    imageio_ffmpeg = extras.require("video", "imageio_ffmpeg", "forksim replay --video")
    gen = imageio_ffmpeg.write_frames(str(path), (width, height), fps=fps, codec="libx264", pix_fmt_in="rgb24",
                                      macro_block_size=2, quality=7, ffmpeg_log_level="error")
    gen.send(None)
    return gen


class VideoScene:
    """Frames of one logged ride: the chase view with the course and sky, and the overlay."""

    def __init__(self, log, width_px: int, height_px: int, *, travel_max_m: float | None = None,
                 split_m_s: float | None = None, overlay: bool = True):
        if log.poses is None or log.poses.t_s.size == 0:
            raise LogError(f"{log.path}: no poses (/tf) to render")
        missing = missing_attachment(log, MODEL_ATTACHMENT)
        if missing:
            raise LogError(f"{log.path}: nothing to render: {missing}")
        if width_px % 2 or height_px % 2 or width_px < 16 or height_px < 16:
            raise LogError(f"--video size must be even and >= 16 px, got {width_px}x{height_px}")
        model = model_from_bytes(log.attachments[MODEL_ATTACHMENT])
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width_px)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height_px)
        model.vis.headlight.ambient[:] = 0.45  # chosen: daylight-bright for video (MuJoCo's default is 0.1)
        model.vis.headlight.diffuse[:] = 0.55
        model.vis.map.zfar = max(float(model.vis.map.zfar), 4 * (AHEAD_M + GRASS_WIDTH_M) / float(model.stat.extent))
        terrain = np.load(io.BytesIO(log.attachments[TERRAIN_ATTACHMENT])) if TERRAIN_ATTACHMENT in log.attachments \
            else {"x_m": np.zeros(0), "z_m": np.zeros(0)}
        self.x_m, self.z_m = np.asarray(terrain["x_m"]), np.asarray(terrain["z_m"])
        self.poses = log.poses
        #: the ride's end: its last logged sample of any kind (the poses stop up to a pose period before)
        self.end_s = max([float(self.poses.t_s[-1])] + [float(ch["t_s"][-1]) for ch in log.channels.values()
                                                       if "t_s" in ch and len(ch["t_s"])])
        self.player = PosePlayer(model, self.poses.body_names)
        names = [n.rsplit("/", 1)[-1] for n in self.poses.body_names]  # "body/frame" in log format 2
        self.target = names.index("frame") if "frame" in names else int(self.player.cols[0])
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.distance, self.cam.azimuth, self.cam.elevation = (CAMERA_DISTANCE_M, CAMERA_AZIMUTH_DEG,
                                                                    CAMERA_ELEVATION_DEG)
        try:
            self.renderer = mujoco.Renderer(model, height_px, width_px, max_geom=10000)
        except Exception as exc:  # noqa: BLE001 -- GL context creation fails with backend-specific types
            gl = os.environ.get("MUJOCO_GL", "")
            raise LogError(f"--video: no offscreen OpenGL context with MUJOCO_GL={gl!r} ({exc}); "
                           "try MUJOCO_GL=egl, or MUJOCO_GL=osmesa (Debian: apt install libosmesa6)") from None
        self.overlay = None
        if overlay and "/fork" in log.channels:
            from forksim.replay.overlay import Overlay
            from forksim.replay.plots import HIGH_SPEED_SPLIT_M_S

            travel = travel_max_m or float((log.config() or {}).get("travel_m") or 0.0) or \
                float(np.max(log.channels["/fork"]["travel_m"]))
            self.overlay = Overlay(log, width_px, height_px, travel_max_m=travel,
                                   split_m_s=split_m_s or HIGH_SPEED_SPLIT_M_S)

    def times(self, fps: float) -> np.ndarray:
        """The frames' times: start + k / fps for every k whose frame starts before the ride's end
        (`end_s`), so a 3.0 s ride at 30 fps is 90 frames and its MP4 lasts 3.0 s. Past the last
        pose (logged at pose_rate_hz, 0.1 s apart) a frame holds it, while the overlay runs on."""
        start = float(self.poses.t_s[0])
        n = max(1, math.ceil((self.end_s - start) * fps - 1e-9))
        return start + np.arange(n) / fps

    def frame(self, t: float) -> np.ndarray:
        """The RGB frame (height, width, 3) at time t."""
        p = self.poses
        pos, quat = interpolate_poses(p.t_s, p.pos, p.quat_wxyz, float(t))
        self.player.set(pos, quat)
        bike = pos[self.target]
        self.cam.lookat[:] = (bike[0] + LOOK_AHEAD_M, bike[1], bike[2] - LOOK_BELOW_M)
        r = self.renderer
        r.update_scene(self.player.data, camera=self.cam)
        add_course(r.scene, self.x_m, self.z_m, float(bike[0]))
        img = paint_sky(np.array(r.render()))
        if self.overlay is not None:
            self.overlay.draw(img, float(t))
        return img

    def close(self) -> None:
        self.renderer.close()


def paint_sky(rgb: np.ndarray) -> np.ndarray:
    """A vertical gradient from SKY_TOP to SKY_HORIZON where nothing was drawn. MuJoCo clears to black
    and every surface here gets the headlight's ambient light, so pure black is background (one
    render, no depth read-back: reading pixels is most of a frame's cost on a software renderer)."""
    h = rgb.shape[0]
    grad = SKY_TOP + (SKY_HORIZON - SKY_TOP) * (np.arange(h, dtype=np.float32) / max(h - 1, 1))[:, None]
    empty = ~rgb.any(axis=2)
    rgb[empty] = np.broadcast_to(grad[:, None, :], rgb.shape)[empty].astype(np.uint8)
    return rgb


def render_video(log, out_path, *, fps: float = 30.0, width_px: int = 640, height_px: int = 360,
                 travel_max_m: float | None = None, split_m_s: float | None = None, progress: bool = True) -> int:
    """Render `log` (a forksim.log.RideLog) to an MP4; returns the number of frames."""
    if not fps > 0:
        raise LogError(f"--fps must be > 0, got {fps}")
    scene = VideoScene(log, width_px, height_px, travel_max_m=travel_max_m, split_m_s=split_m_s)
    times = scene.times(fps)
    out = pathlib.Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        # whole or not at all: a ride interrupted mid-render leaves no half-written MP4 under its name
        with outputs.replacing(out) as tmp:
            writer = _ffmpeg_writer(tmp, width_px, height_px, fps)
            try:
                with progress_bar(times, desc="render", unit="frame", enabled=progress) as frames:
                    for t in frames:
                        writer.send(np.ascontiguousarray(scene.frame(float(t))).tobytes())
            finally:
                writer.close()
    finally:
        scene.close()
    return int(times.size)
