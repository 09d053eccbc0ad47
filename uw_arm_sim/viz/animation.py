"""``uwarm animate``: the arm moving in the water, drawn from bags alone (matplotlib, Agg).

Each frame shows, at one sim time common to every run: the links as their radii, the
joints, the desired end-effector path and the actual trail so far, the water velocity
(current + wave) at the hydro points as arrows with a key, the water surface at that
instant, the sim time and each run's tracking error |p(q) - p(q_d)|. An arm whose joint
axes stay parallel is drawn in its plane (seen along the axes), any other in 3D; the
camera spans the arm's reach about its base. Runs go side by side, or in one view
(``overlay``). The GIF is written by Pillow, an MP4 by ffmpeg where it is installed.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import animation as mpl_animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from rosbags.highlevel import AnyReader

from uw_arm_sim.bag import bagio, integrity
from uw_arm_sim.model.sea import OceanParams
from uw_arm_sim.viz import scene
from uw_arm_sim.viz.scene import Array

_CAP_POINTS = 7  # points on each half-circle end of a link's outline
_TRAIL_POINTS = 1500  # at most this many points in a trail or path (downsampled)


@dataclass
class Run:
    """One recorded run as drawn: its label, bag arrays, arm and ocean."""

    label: str
    arrays: Mapping[str, Any]
    arm: scene.Arm
    ocean: OceanParams
    ee: Array = field(init=False)  #: end effector at every step, (N+1, 3)
    ee_desired: Array = field(init=False)  #: at every desired row
    error: Array = field(init=False)  #: |p(q_k) - p(q_d)| per step (nan unanswered), m

    def __post_init__(self) -> None:
        for key in ("t", "q"):
            if key not in self.arrays or not len(self.arrays[key]):
                raise ValueError(f"{self.label}: the bag has no /joint_states to animate")
        self.ee = scene.end_effector(self.arrays["q"], self.arm)
        qd = self.arrays.get("qd")
        self.ee_desired = scene.end_effector(qd, self.arm) if qd is not None and len(qd) \
            else np.empty((0, 3))
        self.error = np.full(len(self.ee), np.nan)
        td = self.arrays.get("t_desired")
        if td is not None and len(self.ee_desired):
            _, i, j = np.intersect1d(self.arrays["t"], td[:len(self.ee_desired)],
                                          return_indices=True)
            self.error[i] = np.linalg.norm(self.ee[i] - self.ee_desired[j], axis=-1)

    @property
    def t(self) -> Array:
        return np.asarray(self.arrays["t"], dtype=np.float64)


def ocean_of_bag(path: str | Path, allow_damaged: bool = False) -> OceanParams:
    """The ocean a run had: its ocean node's parameters as /parameter_events recorded
    them (declared, then changed; the last value of each), the defaults for the rest."""
    values: dict[str, Any] = {}
    report = integrity.require_intact(path, allow_damaged)
    if report.damaged:
        events = [m for _, m in bagio.read_intact(report).get("/parameter_events", [])]
    else:
        with AnyReader([Path(path)], default_typestore=bagio.TYPESTORE) as reader:
            conns = [c for c in reader.connections if c.topic == "/parameter_events"]
            events = [reader.deserialize(raw, c.msgtype)
                      for c, _, raw in reader.messages(connections=conns)] if conns else []
    for event in events:
        scene.apply_parameter_event(values, event)
    return scene.ocean_of(values)


def load_run(label: str, bag: str | Path, allow_damaged: bool = False) -> Run:
    arrays = bagio.bag_arrays(bag, allow_damaged=allow_damaged)
    return Run(label, arrays, scene.run_arm(arrays), ocean_of_bag(bag, allow_damaged))


def frame_times(runs: Sequence[Run], fps: float, speed: float | None = None,
                every: int | None = None) -> Array:
    """Sim times of the frames, s: every ``speed / fps`` s (``every`` steps of the first
    run instead, if given) from the earliest first step to the latest last one."""
    if fps <= 0:
        raise ValueError(f"--fps must be > 0, got {fps:g}")
    if every is not None and speed is not None:
        raise ValueError("give --speed or --every, not both")
    start = min(float(r.t[0]) for r in runs)
    end = max(float(r.t[-1]) for r in runs)
    if every is not None:
        if every < 1:
            raise ValueError(f"--every must be >= 1 step, got {every}")
        t = runs[0].t
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 1e-3
        spacing = every * dt
    else:
        speed = 1.0 if speed is None else speed
        if speed <= 0:
            raise ValueError(f"--speed must be > 0 sim s per video s, got {speed:g}")
        spacing = speed / fps
    n = int(np.floor((end - start) / spacing + 1e-6)) + 1
    return start + spacing * np.arange(n)


def _thin(points: Array) -> Array:
    step = max(1, len(points) // _TRAIL_POINTS)
    return points[::step] if step == 1 else np.concatenate((points[::step], points[-1:]))


def capsule(a: Array, b: Array, radius: float) -> Array:
    """Outline of the 2D segment a-b thickened by ``radius``, (2 * _CAP_POINTS, 2)."""
    d = b - a
    heading = float(np.arctan2(d[1], d[0])) if np.linalg.norm(d) > 0 else 0.0
    half = np.linspace(-np.pi / 2, np.pi / 2, _CAP_POINTS)
    ends = [b + radius * np.stack((np.cos(heading + half), np.sin(heading + half)), -1),
            a + radius * np.stack((np.cos(heading + np.pi + half),
                                   np.sin(heading + np.pi + half)), -1)]
    return np.concatenate(ends)


def cylinder_faces(a: Array, b: Array, radius: float, sides: int = 8) -> list[Array]:
    """Quads of a cylinder of ``radius`` about the 3D segment a-b, each (4, 3)."""
    d = b - a
    axis = d / np.linalg.norm(d) if np.linalg.norm(d) > 0 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    angles = np.linspace(0.0, 2 * np.pi, sides + 1)
    ring = radius * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v)
    return [np.stack((a + ring[i], a + ring[i + 1], b + ring[i + 1], b + ring[i]))
            for i in range(sides)]


class Panel:
    """One view (axes) of one or more runs, redrawn by :meth:`draw` at a frame's steps."""

    def __init__(self, fig: Figure, slot: Any, runs: Sequence[Run], title: str) -> None:
        self.runs = list(runs)
        first = self.runs[0]
        qs = np.concatenate([r.arrays["q"][:: max(1, len(r.arrays["q"]) // 200)]
                             for r in self.runs])
        self.plane = scene.view_plane(qs, first.arm)
        self.base = first.arm.model.base
        self.half = 1.15 * max(r.arm.reach for r in self.runs)
        speed = max(scene.max_water_speed(r.arrays) for r in self.runs)
        #: arrow length per unit water speed, m per m/s
        self.arrow_scale = 0.3 * self.half / speed if speed > 0 else 0.0
        self.key_speed = float(f"{speed:.1g}") if speed > 0 else 0.0
        self.ax: Any = fig.add_subplot(slot, projection=None if self.plane is not None
                                       else "3d")
        self.ax.set_title(title, fontsize=9)
        self.joint_lines: list[Any] = []  #: per run: the joints and tip (test reads these)
        self.trails: list[Any] = []
        self.links: list[Any] = []
        self.arrows: list[Any] = []
        self.texts: list[Any] = []
        if self.plane is None:
            self._setup_3d()
        else:
            self._setup_2d(self.plane)

    # --- views -------------------------------------------------------------------------
    def project(self, points: Array) -> Array:
        """World points (..., 3) as the view's coordinates (..., 2) or (..., 3)."""
        return points @ self.plane.T if self.plane is not None else points

    def _surface_near(self) -> bool:
        """The surface lies within the view (else a note says how far above it is)."""
        return self.base[2] + self.half >= -0.5 * self.half

    def _setup_2d(self, plane: Array) -> None:
        ax, c = self.ax, self.project(self.base)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.2)
        self.horizontal = bool(abs(np.cross(plane[0], plane[1])[2]) > 0.5)
        ax.set_xlim(c[0] - self.half, c[0] + self.half)
        low, high = c[1] - self.half, c[1] + self.half
        amp = float(self.runs[0].ocean.wave_amplitude)
        self.surface: Any = None
        if self.horizontal:
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            self.surface = ax.imshow(np.zeros((2, 2)), origin="lower", cmap="Blues_r",
                                     vmin=-max(amp, 1e-3), vmax=max(amp, 1e-3), alpha=0.45,
                                     extent=(c[0] - self.half, c[0] + self.half, low, high),
                                     zorder=0, interpolation="bilinear")
            ax.figure.colorbar(self.surface, ax=ax, shrink=0.7, pad=0.02,
                               label="surface elevation η (m)")
        else:
            ax.set_xlabel("horizontal (m)")
            ax.set_ylabel("z (m)")
            if self._surface_near():
                high = max(high, amp * 1.5 + 0.05 * self.half)
                (self.surface,) = ax.plot([], [], color="tab:blue", lw=1.5, label="surface")
            else:
                ax.text(0.02, 0.98, f"surface {-(c[1] + self.half):.1f} m above the view",
                        transform=ax.transAxes, va="top", fontsize=7, color="tab:blue")
        ax.set_ylim(low, high)
        self._setup_common()

    def _setup_3d(self) -> None:
        ax, c, h = self.ax, self.base, self.half
        ax.set_xlim(c[0] - h, c[0] + h)
        ax.set_ylim(c[1] - h, c[1] + h)
        top = max(c[2] + h, 0.1) if self._surface_near() else c[2] + h
        ax.set_zlim(c[2] - h, top)
        ax.set_box_aspect((2 * h, 2 * h, top - c[2] + h))
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        self.surface = None
        if not self._surface_near():
            ax.text2D(0.02, 0.98, f"surface {-(c[2] + h):.1f} m above the view",
                      transform=ax.transAxes, va="top", fontsize=7, color="tab:blue")
        self._setup_common()

    def _setup_common(self) -> None:
        ax, dim3 = self.ax, self.plane is None
        for i, run in enumerate(self.runs):
            color = f"C{i}" if len(self.runs) > 1 else "C0"
            path = self.project(_thin(run.ee_desired)) if len(run.ee_desired) else \
                np.empty((0, 3 if dim3 else 2))
            ax.plot(*path.T, "--", color="0.35", lw=1.0,
                    label="desired path" if i == 0 else None)
            (trail,) = ax.plot(*np.empty((3 if dim3 else 2, 0)), color=color, lw=1.0,
                               alpha=0.8, label=f"{run.label} trail")
            (joints,) = ax.plot(*np.empty((3 if dim3 else 2, 0)), "o", color="k", ms=3,
                                zorder=5)
            self.trails.append(trail)
            self.joint_lines.append(joints)
            if dim3:
                from mpl_toolkits.mplot3d.art3d import Poly3DCollection

                links = Poly3DCollection([], facecolor=color, edgecolor=color, alpha=0.55)
                ax.add_collection3d(links)
                self.links.append(links)
            else:
                self.links.append([ax.add_patch(Polygon(np.zeros((3, 2)), closed=True,
                                                        facecolor=color, alpha=0.6,
                                                        edgecolor="k", lw=0.6, zorder=4))
                                   for _ in range(run.arm.model.dof)])
            self.arrows.append(None)
            self.texts.append(ax.text2D(0.02, 0.02 + 0.06 * i, "", transform=ax.transAxes,
                                        fontsize=8, color=color) if dim3 else
                              ax.text(0.02, 0.02 + 0.06 * i, "", transform=ax.transAxes,
                                      fontsize=8, color=color))
        if self.arrow_scale > 0:
            text = (f"arrows: water velocity, {self.key_speed:g} m/s = "
                    f"{self.key_speed * self.arrow_scale:.2g} m")
            if dim3:
                ax.text2D(0.98, 0.98, text, transform=ax.transAxes, ha="right", va="top",
                          fontsize=7, color="tab:red")
            else:
                ax.text(0.98, 0.98, text, transform=ax.transAxes, ha="right", va="top",
                        fontsize=7, color="tab:red")
        ax.legend(loc="lower right", fontsize=7)

    # --- a frame -----------------------------------------------------------------------
    def draw(self, t: float, steps: Sequence[int]) -> None:
        """Redraw at sim time t, run i at its step ``steps[i]``."""
        self._draw_surface(t)
        for i, (run, k) in enumerate(zip(self.runs, steps, strict=True)):
            q = run.arrays["q"][k]
            start, end = scene.link_segments(q, run.arm)
            self.joint_lines[i].set_data(*self.project(scene.joint_points(q, run.arm)).T[:2])
            if self.plane is None:
                self.joint_lines[i].set_3d_properties(scene.joint_points(q, run.arm)[:, 2])
                faces = [f for a, b, r in zip(start, end, run.arm.radius, strict=True)
                         for f in cylinder_faces(a, b, float(r))]
                self.links[i].set_verts(faces)
            else:
                for patch, a, b, r in zip(self.links[i], self.project(start),
                                          self.project(end), run.arm.radius, strict=True):
                    patch.set_xy(capsule(a, b, float(r)))
            trail = self.project(_thin(run.ee[:k + 1]))
            self.trails[i].set_data(*trail.T[:2])
            if self.plane is None:
                self.trails[i].set_3d_properties(trail[:, 2])
            self._draw_arrows(i, run, k)
            err = run.error[k]
            self.texts[i].set_text(f"{run.label}: error {1e3 * err:.2f} mm"
                                   if np.isfinite(err) else f"{run.label}: error -")

    def _draw_surface(self, t: float) -> None:
        ocean = self.runs[0].ocean
        if self.plane is None:
            if self.surface is not None:
                self.surface.remove()
                self.surface = None
            if self._surface_near():
                x, y, z = scene.surface_patch(self.base, self.half, t, ocean)
                self.surface = self.ax.plot_wireframe(x, y, z, color="tab:blue", lw=0.6,
                                                      alpha=0.7)
        elif self.horizontal:
            (x0, x1), (y0, y1) = self.ax.get_xlim(), self.ax.get_ylim()
            x, y = np.meshgrid(np.linspace(x0, x1, 48), np.linspace(y0, y1, 48))
            self.surface.set_data(scene.surface_elevation(x, y, t, ocean))
        elif self.surface is not None:
            plane = self.plane
            assert plane is not None
            s = np.linspace(*self.ax.get_xlim(), 120)
            world = s[:, None] * plane[0]
            self.surface.set_data(s, scene.surface_elevation(world[:, 0], world[:, 1], t,
                                                             ocean))

    def _draw_arrows(self, i: int, run: Run, k: int) -> None:
        water = scene.water_velocity(run.arrays, k)
        if water is None or self.arrow_scale == 0.0:
            return
        points, velocity = water
        tails, vectors = self.project(points), self.project(velocity) * self.arrow_scale
        if self.plane is None:
            if self.arrows[i] is not None:
                self.arrows[i].remove()
            self.arrows[i] = self.ax.quiver(*tails.T, *vectors.T, color="tab:red",
                                            arrow_length_ratio=0.25, lw=1.2)
        elif self.arrows[i] is None:
            self.arrows[i] = self.ax.quiver(*tails.T, *vectors.T, color="tab:red",
                                            angles="xy", scale_units="xy", scale=1.0,
                                            width=0.006, zorder=6)
        else:
            self.arrows[i].set_offsets(tails)
            self.arrows[i].set_UVC(*vectors.T)


class Animation:
    """The figure of some runs and its frames at common sim times."""

    def __init__(self, runs: Sequence[Run], times: Array, overlay: bool = False,
                 dpi: float = 80.0) -> None:
        if not runs:
            raise ValueError("no run to animate")
        self.runs, self.times, self.dpi = list(runs), np.asarray(times), dpi
        groups = [self.runs] if overlay or len(self.runs) == 1 else [[r] for r in self.runs]
        self.fig = Figure(figsize=(5.6 * len(groups), 5.0), layout="constrained")
        FigureCanvasAgg(self.fig)
        grid = self.fig.add_gridspec(1, len(groups))
        self.panels = [Panel(self.fig, grid[0, i], group, " vs ".join(r.label for r in group))
                       for i, group in enumerate(groups)]
        self.title = self.fig.suptitle("")
        #: steps[f][i]: the step of run i that frame f shows
        self.steps = np.stack([scene.steps_at(r.t, self.times) for r in self.runs], axis=-1)

    def draw(self, frame: int) -> None:
        t = float(self.times[frame])
        self.title.set_text(f"t = {t:6.3f} s (sim time)")
        at = dict(zip(map(id, self.runs), self.steps[frame], strict=True))
        for panel in self.panels:
            panel.draw(t, [int(at[id(r)]) for r in panel.runs])

    def save(self, out: str | Path, fps: float, progress: Any = None) -> Path:
        """Write every frame to ``out`` (.gif by Pillow, .mp4 by ffmpeg)."""
        out = Path(out)
        writer = writer_for(out, fps)
        out.parent.mkdir(parents=True, exist_ok=True)
        with writer.saving(self.fig, str(out), self.dpi):
            for f in range(len(self.times)):
                self.draw(f)
                writer.grab_frame()
                if progress is not None:
                    progress.update()
        return out


def writer_for(out: Path, fps: float) -> Any:
    """Pillow for .gif; ffmpeg for .mp4, where it is installed."""
    suffix = out.suffix.lower()
    if suffix == ".gif":
        return mpl_animation.PillowWriter(fps=fps)
    if suffix == ".mp4":
        if shutil.which("ffmpeg") is None:
            raise ValueError(f"{out}: writing .mp4 needs ffmpeg, which is not on PATH; "
                             "install it (apt-get install ffmpeg) or write a .gif")
        return mpl_animation.FFMpegWriter(fps=fps, codec="libx264",
                                          extra_args=["-pix_fmt", "yuv420p"])
    raise ValueError(f"--out {out}: expected a .gif or .mp4 file")


def animate(bags: Mapping[str, str | Path], out: str | Path, *, fps: float = 20.0,
            speed: float | None = None, every: int | None = None, overlay: bool = False,
            allow_damaged: bool = False, dpi: float = 80.0, progress: Any = None) -> Path:
    """Read the bags (label -> bag), draw the frames and write ``out``."""
    writer_for(Path(out), fps)  # a bad --out fails before any bag is read
    runs = [load_run(label, bag, allow_damaged) for label, bag in bags.items()]
    anim = Animation(runs, frame_times(runs, fps, speed, every), overlay, dpi)
    if progress is not None:
        progress = progress(len(anim.times))
    try:
        return anim.save(out, fps, progress)
    finally:
        if progress is not None:
            progress.close()
