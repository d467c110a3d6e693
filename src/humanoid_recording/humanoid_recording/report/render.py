"""Pictures of a run: MuJoCo off-screen renders of the recorded states (side camera tracking the
base), keyframe strips and the video of the whole run at real time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from humanoid_description.joints import JOINT_NAMES
from humanoid_recording.report.physics import StateArrays
from humanoid_recording.report.plots import PHASE_COLOURS, pyplot
from humanoid_recording.report.run_data import RunData, nearest_index

# How long after touchdown the landing strip looks, s.
LANDING_STRIP_S = 1.2

# Robot colours: torso, left / right legs, left / right arms, feet.
_TORSO_RGBA = (0.22, 0.30, 0.55, 1.0)
_LEFT_LEG_RGBA = (0.93, 0.52, 0.16, 1.0)
_RIGHT_LEG_RGBA = (0.12, 0.58, 0.60, 1.0)
_LEFT_ARM_RGBA = (0.98, 0.74, 0.45, 1.0)
_RIGHT_ARM_RGBA = (0.50, 0.82, 0.82, 1.0)
_FOOT_RGBA = (0.12, 0.12, 0.14, 1.0)
ROBOT_GEOM_GROUP = 1  # robot geoms are drawn in group 1, the scene in group 0


def build_render_model(scene: str = 'flat', scene_height: float | None = None,
                       max_size: tuple[int, int] = (640, 480)):
    """The sim's MuJoCo model dressed for pictures: coloured robot geoms (group 1), checker
    floor, sky, a shadow-casting light that follows the robot.

    Only the look changes; bodies, joints and geoms are those of
    ``humanoid_description.model.build_mujoco_spec`` (the collision geoms are what you see).
    """
    import mujoco

    from humanoid_description.model import build_mujoco_spec
    spec = build_mujoco_spec(scene, scene_height)
    spec.compiler.discardvisual = False  # keep the textures and materials added here
    spec.add_texture(name='report_checker', type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.80, 0.82, 0.84],
                     rgb2=[0.58, 0.61, 0.64], width=256, height=256)
    spec.add_texture(name='report_sky', type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.70, 0.80, 0.92],
                     rgb2=[0.97, 0.98, 1.0], width=64, height=384)
    floor = spec.add_material(name='report_floor', texrepeat=[2, 2], texuniform=True,
                              reflectance=0.0)
    floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = 'report_checker'
    for geom in spec.geoms:
        body = geom.parent.name
        if body == 'world':
            if geom.name == 'ground':
                geom.material = 'report_floor'
                geom.rgba = [1, 1, 1, 1]
            continue
        geom.group = ROBOT_GEOM_GROUP
        geom.rgba = list(_robot_colour(body))
    for light in spec.lights:
        light.castshadow = False
        light.diffuse = [0.25, 0.25, 0.25]
        light.specular = [0.05, 0.05, 0.05]
    spec.worldbody.add_light(name='report_key', pos=[0.8, -2.0, 3.0], dir=[-0.25, 0.55, -0.8],
                             diffuse=[0.55, 0.55, 0.55], specular=[0.15, 0.15, 0.15],
                             castshadow=True, cutoff=45, exponent=1,
                             mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM)
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.30, 0.30, 0.30]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    spec.visual.global_.offwidth = max(int(max_size[0]), 64)
    spec.visual.global_.offheight = max(int(max_size[1]), 64)
    spec.visual.quality.shadowsize = 2048
    return spec.compile()


def _robot_colour(body: str) -> tuple[float, ...]:
    if 'foot' in body or 'toe' in body or 'heel' in body:
        return _FOOT_RGBA
    left = body.startswith('left')
    if 'arm' in body or 'shoulder' in body or 'elbow' in body:
        return _LEFT_ARM_RGBA if left else _RIGHT_ARM_RGBA
    if body.startswith(('left', 'right')):
        return _LEFT_LEG_RGBA if left else _RIGHT_LEG_RGBA
    return _TORSO_RGBA


class RunRenderer:
    """Off-screen renders of recorded states: side camera (from -y, x to the right) looking at
    the base. Use as a context manager (frees the GL context)."""

    def __init__(self, scene: str = 'flat', scene_height: float | None = None,
                 width: int = 480, height: int = 360, distance: float = 1.8,
                 elevation: float = -8.0, fast: bool = False) -> None:
        import mujoco
        self._mujoco = mujoco
        self.model = build_render_model(scene, scene_height, (width, height))
        if fast:  # video frames: cheaper shadows and no multisampling (software GL)
            self.model.vis.quality.shadowsize = 1024
            self.model.vis.quality.offsamples = 0
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, int(height), int(width))
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.azimuth = 90.0
        self.camera.elevation = elevation
        self.camera.distance = distance
        self.option = mujoco.MjvOption()
        self.option.sitegroup[:] = 0  # the touch-sensor zones are not part of the robot
        self._qpos_adr = np.array([self.model.jnt_qposadr[self.model.joint(n).id]
                                   for n in JOINT_NAMES])
        free = [j for j in range(self.model.njnt)
                if self.model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        self._free_adr = int(self.model.jnt_qposadr[free[0]])

    def render(self, position, quat_wxyz, joints, lookat, show_robot: bool = True) -> np.ndarray:
        """One RGB frame (height, width, 3) uint8 of the robot in that state."""
        mujoco = self._mujoco
        qpos = self.data.qpos
        qpos[self._free_adr:self._free_adr + 3] = position
        quat = np.asarray(quat_wxyz, dtype=float)
        qpos[self._free_adr + 3:self._free_adr + 7] = quat / max(np.linalg.norm(quat), 1e-12)
        qpos[self._qpos_adr] = np.nan_to_num(np.asarray(joints, dtype=float))
        mujoco.mj_forward(self.model, self.data)
        self.camera.lookat[:] = lookat
        self.option.geomgroup[ROBOT_GEOM_GROUP] = 1 if show_robot else 0
        self.renderer.update_scene(self.data, self.camera, self.option)
        return self.renderer.render().copy()

    def close(self) -> None:
        """Free the GL context."""
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def __enter__(self) -> RunRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _scene_of(run: RunData) -> tuple[str, float | None]:
    from humanoid_description.model import SCENES
    plan = run.plan
    if plan is None or plan.scene not in SCENES:
        return 'flat', None
    return plan.scene, (float(plan.scene_height) or None)


def _lookat_height(states: StateArrays) -> float:
    """One camera height for the whole run (the ground stays put in the frame)."""
    return float(np.clip(0.8 * np.median(states.position[:, 2]), 0.3, 1.2))


def iter_renders(run: RunData, states: StateArrays, times, width: int, height: int,
                 fast: bool = False):
    """Frames of the recorded state nearest each sim time, one at a time (one GL context);
    the camera tracks the base x, y at one height for the whole run."""
    scene, scene_height = _scene_of(run)
    index = nearest_index(states.time, np.asarray(times, dtype=float))
    z = _lookat_height(states)
    with RunRenderer(scene, scene_height, width, height, fast=fast) as renderer:
        for i in index:
            lookat = [states.position[i, 0], states.position[i, 1], z]
            yield renderer.render(states.position[i], states.quat_wxyz[i], states.q[i], lookat)


def render_states(run: RunData, states: StateArrays, times, width: int, height: int,
                  fast: bool = False) -> list[np.ndarray]:
    """All frames of :func:`iter_renders` as a list (for a few keyframes)."""
    return list(iter_renders(run, states, times, width, height, fast))


def keyframe_times(run: RunData, count: int = 8) -> np.ndarray:
    """``count`` sim times from the take-off start to a little after touchdown."""
    start = run.takeoff_start if run.takeoff_start is not None else run.start_time
    end = run.touchdown + 0.15 if run.touchdown is not None else run.end_time
    if run.touchdown is None and run.plan is not None and run.plan_start is not None:
        end = run.plan_start + float(run.plan.touchdown_time) + 0.15
    start = max(start, run.start_time)
    end = min(max(end, start), run.end_time)
    return np.linspace(start, end, count)


def landing_times(run: RunData, count: int = 8) -> np.ndarray:
    """``count`` sim times over the :data:`LANDING_STRIP_S` after touchdown (or the end)."""
    start = run.touchdown if run.touchdown is not None else max(
        run.start_time, run.end_time - LANDING_STRIP_S)
    end = min(start + LANDING_STRIP_S, run.end_time)
    return np.linspace(start, max(start, end), count)


def save_strip(run: RunData, frames: list[np.ndarray], times, path: Path, title: str) -> None:
    """Frames side by side, each titled with its sim time and phase."""
    plt = pyplot()
    height, width = frames[0].shape[:2]
    scale = 1.0 / 90.0
    fig, axes = plt.subplots(1, len(frames), figsize=(len(frames) * width * scale,
                                                      height * scale + 0.7))
    for ax, frame, time in zip(np.atleast_1d(axes), frames, times):
        ax.imshow(frame)
        ax.set_axis_off()
        phase = run.phase_at(float(time))
        ax.set_title(f't = {time:.3f} s\n{phase}', fontsize=9,
                     color=PHASE_COLOURS.get(phase, 'k') if phase != 'STAND' else 'k')
    fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(left=0.005, right=0.995, bottom=0.01, top=1 - 0.7 / (
        height * scale + 0.7), wspace=0.02)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _phase_bar(run: RunData, width: int, rows: int = 6) -> np.ndarray:
    """A (rows, width, 3) strip coloured by phase over the whole run (for video frames)."""
    bar = np.full((rows, width, 3), 200, dtype=np.uint8)
    span = max(run.end_time - run.start_time, 1e-9)
    for phase in run.phases:
        a = int((max(phase.start, run.start_time) - run.start_time) / span * width)
        b = int((min(phase.end, run.end_time) - run.start_time) / span * width)
        colour = PHASE_COLOURS.get(phase.name, '#dddddd').lstrip('#')
        bar[:, max(a, 0):max(b, a + 1)] = [int(colour[k:k + 2], 16) for k in (0, 2, 4)]
    return bar


def write_video(run: RunData, states: StateArrays, path: Path, width: int = 480,
                height: int = 360, fps: float = 30.0) -> Path:
    """The whole run at real time (state nearest each frame time) as MP4 (imageio-ffmpeg);
    a 10 fps GIF when ffmpeg is not there. Frames are streamed, never all in memory.

    Each frame has a bar at the bottom: the phases over the run and a white mark at now.
    Returns the path written (``.mp4`` or ``.gif``).
    """
    width, height = _even(width), _even(height)
    writer, written, fps = _video_writer(Path(path), fps)
    times = np.arange(states.time[0], states.time[-1] + 1e-9, 1.0 / fps)
    bar = _phase_bar(run, width)
    span = max(run.end_time - run.start_time, 1e-9)
    with writer:
        for frame, time in zip(iter_renders(run, states, times, width, height, fast=True),
                               times):
            mark = int(np.clip((time - run.start_time) / span * (width - 1), 0, width - 1))
            frame[-bar.shape[0]:] = bar
            frame[-bar.shape[0]:, max(mark - 1, 0):mark + 2] = 255
            writer.append_data(frame)
    return written


def _video_writer(path: Path, fps: float):
    """(imageio writer, path, fps): MP4 through imageio-ffmpeg, else a GIF."""
    import imageio.v2 as imageio
    try:
        import imageio_ffmpeg
        imageio_ffmpeg.get_ffmpeg_exe()
        writer = imageio.get_writer(str(path), format='FFMPEG', fps=fps, codec='libx264',
                                    macro_block_size=2, pixelformat='yuv420p',
                                    ffmpeg_log_level='error')
        return writer, path, fps
    except (ImportError, RuntimeError, OSError, ValueError):
        gif = path.with_suffix('.gif')
        return imageio.get_writer(str(gif), mode='I', duration=100, loop=0), gif, 10.0


def _even(value: int) -> int:
    return max(16, int(value) // 2 * 2)
