"""Play one skill in the lockstep rig and optionally film it (``scripts/play_skill.py``)::

    python scripts/play_skill.py walk --vx 0.5 --seconds 5 --video walk.mp4
    python scripts/play_skill.py get_up --seed 3 --video get_up.mp4

The skill runs on the executor core the node runs (``SkillRig``: state in, one 20 ms tick,
its command for five physics steps), requested the way the brain or a teleop would: walk
gets ``--vx/--vy/--wz`` as a fresh /cmd_vel every tick, the other skills a request every
``REQUEST_EVERY_S`` (well inside the executor's decision timeout), ``get_up`` starts from a
seeded fall. Frames come from the offscreen renderer (``petcat_sim.render``) and go into an
H.264 MP4 (``petcat_sim.video.Mp4Writer``, the "record" extra).
"""

from __future__ import annotations

import argparse
import pathlib
from dataclasses import asdict, dataclass, field

import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.types import Mode, SkillId
from petcat_runtime import manifest
from petcat_skills.executor import SkillExecutorCore
from petcat_skills.rig import SkillRig

#: What can be played: the brain's skills and get_up (the executor's recovery).
SKILLS = ("walk", "crouch", "lie_belly", "stay", "get_up")
GET_UP = "get_up"
#: A brain decides every 1.5-4 s; the executor gives up on a silent brain after 8 s.
REQUEST_EVERY_S = 4.0
#: Video frame rate: every second control period (50 Hz control).
DEFAULT_FPS = 25


@dataclass
class PlayResult:
    skill: str
    seconds: float
    ticks: int
    frames: int = 0
    video: str | None = None
    final_position: list[float] = field(default_factory=list)
    final_trunk_z: float = 0.0
    active_skills: list[str] = field(default_factory=list)
    """the executor's active skill at each change, in order"""


def play_skill(
    skill: str,
    seconds: float = 5.0,
    cmd_vel: tuple[float, float, float] = (0.0, 0.0, 0.0),
    mode: str | None = None,
    video: pathlib.Path | None = None,
    seed: int = 0,
    scene: str = "flat",
    camera: str = "follow",
    fps: int = DEFAULT_FPS,
    size: tuple[int, int] = (640, 480),
    models_dir: pathlib.Path = manifest.MODELS_DIR,
) -> PlayResult:
    """Run ``skill`` for ``seconds`` of sim time from standing (from a seeded fall for
    get_up), filming it into ``video`` when given; what happened."""
    if skill not in SKILLS:
        raise ValueError(f"unknown skill {skill!r}; use one of {', '.join(SKILLS)}")
    control_hz = int(round(1 / robot.CONTROL_DT))
    if not 0 < fps <= control_hz or control_hz % fps:
        raise ValueError(f"fps {fps} must divide the {control_hz} Hz control rate")
    rig = SkillRig(scene, make_executor=lambda: SkillExecutorCore(pathlib.Path(models_dir)))
    if skill == GET_UP:
        rig.state = rig.physics.reset_fallen(np.random.default_rng(seed))
    else:
        rig.stand()
    ex = rig.fresh_executor()
    if mode is not None:
        ex.set_mode(mode)

    def request(now: float) -> None:
        if skill == GET_UP:
            return
        if skill == "walk":
            ex.set_cmd_vel(cmd_vel, now)
        ex.request_skill(SkillId[skill.upper()])

    ticks = int(round(seconds / robot.CONTROL_DT))
    every = int(round(REQUEST_EVERY_S / robot.CONTROL_DT))
    result = PlayResult(skill=skill, seconds=seconds, ticks=ticks)
    grab = writer = None
    if video is not None:
        from petcat_sim.render import FrameGrabber
        from petcat_sim.video import Mp4Writer

        grab = FrameGrabber(rig.physics.model, *size, camera=camera)
        writer = Mp4Writer(pathlib.Path(video), *size, fps=fps)
    try:
        if skill == GET_UP:
            ex.recover()  # dispatch get_up now, also for a belly-down tangle
        for t in range(ticks):
            if skill == "walk" or t % every == 0:
                request(rig.physics.time)
            _, active = rig.tick()
            if not result.active_skills or result.active_skills[-1] != active:
                result.active_skills.append(active)
            if writer is not None and t % (control_hz // fps) == 0:
                writer.write(grab(rig.physics.data))
    finally:
        if writer is not None:
            writer.close()
            result.frames, result.video = writer.frames, str(video)
        if grab is not None:
            grab.close()
    result.final_position = [round(float(v), 3) for v in rig.state.base.position]
    result.final_trunk_z = result.final_position[2]
    return result


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("skill", choices=SKILLS)
    p.add_argument("--seconds", type=float, default=5.0, help="sim seconds to play")
    p.add_argument("--vx", type=float, default=0.0, help="walk: forward speed, m/s")
    p.add_argument("--vy", type=float, default=0.0, help="walk: sideways speed, m/s")
    p.add_argument("--wz", type=float, default=0.0, help="walk: turn rate, rad/s")
    p.add_argument("--mode", choices=[m.value for m in Mode], default=None,
                   help="the brain's mode the executor sees (crouch height, walk speed)")
    p.add_argument("--video", type=pathlib.Path, default=None, help="film it into this MP4")
    p.add_argument("--seed", type=int, default=0, help="get_up: seed of the fall")
    p.add_argument("--scene", choices=("flat", "living_room"), default="flat")
    p.add_argument("--camera", choices=("follow", "overview"), default="follow")
    p.add_argument("--fps", type=int, default=DEFAULT_FPS, help="video frame rate (divides 50)")
    p.add_argument("--models-dir", type=pathlib.Path, default=manifest.MODELS_DIR)
    args = p.parse_args(argv)
    if args.seconds <= 0:
        p.error("--seconds must be > 0")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    result = play_skill(args.skill, args.seconds, (args.vx, args.vy, args.wz), args.mode,
                        args.video, args.seed, args.scene, args.camera, args.fps,
                        models_dir=args.models_dir)
    for key, value in asdict(result).items():
        print(f"{key}: {value}")
    return 0
