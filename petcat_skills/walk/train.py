#!/usr/bin/env python3
"""Train the walk policy (models/walk.pt) on CPU: calibrate, distil, fine-tune, export.

Stages (each resumable from its files in --run-dir; rerunning skips what is done):

1. calibrate   measure the teacher's speed over a grid of (command c', action scale alpha)
               and build the command map that drives it below its dead zone
2. distill     DAgger of the low-speed expert (teacher + map) into the gait MLP
3. recalibrate re-measure the map on the student's own gait network
4. finetune    PPO on the velocity-tracking reward with a behaviour-cloning anchor
5. final       recalibrate once more (the fine-tune moves the gait's speeds)
6. trim        closed-loop trim of the whole policy on single-axis commands (no drift)
7. export      TorchScript with metadata to models/walk.pt + its MANIFEST.json entry

    python scripts/train_walk.py --teacher ../shared/reference/go1_joystick_teacher.onnx
    python scripts/train_walk.py --smoke          # seconds, for CI; never touches models/
    python scripts/train_walk.py --init-from models/walk.pt --run-dir runs/walk_delay \
        --stages calibrate,finetune,final,trim,export   # fine-tune an exported policy again
    python scripts/train_walk.py --init-from models/walk.pt --anchor init \
        --stages calibrate,finetune,final,trim,export   # the same without the teacher file

The teacher (MuJoCo Playground's Go1 joystick policy, Apache-2.0) is used at training time
only, by path; nothing of it is copied into the project (docs/skills.md says how to export
it to ONNX). Fine-tuning the project's own walk.pt with ``--anchor init`` needs no teacher.
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import platform
import shlex
import sys
import time
from dataclasses import dataclass

import numpy as np
import torch

REPO = pathlib.Path(__file__).resolve().parents[2]

from petcat_runtime import manifest  # noqa: E402
from petcat_skills.cli import parse_dataclass_args  # noqa: E402
from petcat_skills.policy import load_policy_file  # noqa: E402
from petcat_skills.walk import command_map as cmap  # noqa: E402
from petcat_skills.walk import evaluate  # noqa: E402
from petcat_skills.walk.distill import Dagger, DaggerConfig  # noqa: E402
from petcat_skills.walk.env import WalkEnvConfig  # noqa: E402
from petcat_skills.walk.expert import FrozenPolicyExpert, LowSpeedExpert  # noqa: E402
from petcat_skills.walk.export import PROVENANCE, export_walk, record_walk  # noqa: E402
from petcat_skills.walk.finetune import FinetuneConfig, Finetuner  # noqa: E402
from petcat_skills.walk.network import WalkPolicy  # noqa: E402
from petcat_skills.walk.teacher import DEFAULT_TEACHER_PATH, TeacherPolicy  # noqa: E402

STAGES = ("calibrate", "distill", "recalibrate", "finetune", "final", "trim", "export")


@dataclass
class Args:
    teacher: str = str(DEFAULT_TEACHER_PATH)
    """path to go1_joystick_teacher.onnx (third-party, training time only)"""
    run_dir: str = "runs/walk"
    """checkpoints, calibration tables, learning curves, progress.json"""
    stages: str = ",".join(STAGES)
    """comma-separated subset of the stages to run (in order)"""
    seed: int = 0
    threads: int = 1
    """torch threads (the machine is shared: one core by default)"""
    smoke: bool = False
    """tiny everything (seconds), for CI; exports into the run dir, not models/"""
    dagger_iterations: int = 16
    dagger_steps: int = 15_000
    """control steps per DAgger iteration"""
    dagger_updates: int = 500
    """gradient steps per DAgger iteration"""
    finetune_steps: int = 200_000
    finetune_envs: int = 8
    bc_coef: float = 20.0
    """behaviour-cloning anchor weight in the fine-tune"""
    actor_lr: float = 1e-5
    """fine-tune learning rate of the gait network"""
    finetune_command_delay: float = 0.0
    """most extra command-to-motor delay (s) the fine-tune draws per episode, on top of the
    0-1 control period of latency every stage has (0.020: 0-40 ms in all); 0 is how
    models/walk.pt was trained"""
    init_from: str = ""
    """an exported walk.pt to start from instead of distilling: calibrate measures its gait
    network and the fine-tune starts from it (no teacher calibration, no DAgger)"""
    anchor: str = "teacher"
    """what the fine-tune's behaviour-cloning term imitates: 'teacher' (through the command
    map) or 'init', the --init-from policy as it started (no teacher file needed)"""
    export: str = "models/walk.pt"
    """where the policy goes (relative to the repository); outside models/ its manifest entry
    is written beside it instead of into models/MANIFEST.json (a candidate to evaluate)"""


def parse_args(argv: list[str] | None = None) -> Args:
    return parse_dataclass_args(Args, argv, __doc__.split("\n\n")[0])


class Run:
    """Files and progress of one training run."""

    def __init__(self, args: Args) -> None:
        self.args = args
        self.dir = (REPO / args.run_dir).resolve()
        self.dir.mkdir(parents=True, exist_ok=True)
        self.progress_path = self.dir / "progress.json"
        self.progress = (json.loads(self.progress_path.read_text())
                         if self.progress_path.exists() else {"stages": {}})
        self._cpu_mark = time.process_time()

    def done(self, stage: str) -> bool:
        return stage in self.progress["stages"]

    def finish(self, stage: str, seconds: float, **extra: object) -> None:
        """Record a finished stage: wall seconds and this process' CPU seconds since the
        previous stage ended (the machine is shared, so the two differ)."""
        cpu = time.process_time() - self._cpu_mark
        self._cpu_mark = time.process_time()
        self.progress["stages"][stage] = {"seconds": seconds, "cpu_seconds": cpu, **extra}
        self.save()

    def save(self) -> None:
        self.progress_path.write_text(json.dumps(self.progress, indent=1))

    def path(self, name: str) -> pathlib.Path:
        return self.dir / name

    def save_policy(self, name: str, policy: WalkPolicy, calibration: dict) -> None:
        torch.save({"calibration": calibration, "state": policy.state_dict()}, self.path(name))

    def load_policy(self, name: str) -> tuple[WalkPolicy, dict]:
        saved = torch.load(self.path(name), weights_only=False)
        policy = WalkPolicy(cmap.build_command_map(saved["calibration"]))
        missing, unexpected = policy.load_state_dict(saved["state"], strict=False)
        # buffers newer than a checkpoint keep the values the constructor gave them
        if unexpected or set(missing) - {"command_map.residual", "command_map.teacher_limit",
                                         "command_map.moving", "measured"}:
            raise RuntimeError(f"{name}: not a walk policy of this version "
                               f"(missing {missing}, unexpected {unexpected})")
        return policy.eval(), saved["calibration"]


def with_map(policy: WalkPolicy, calibration: dict) -> WalkPolicy:
    """``policy``'s gait network behind the map built from ``calibration``."""
    out = WalkPolicy(cmap.build_command_map(calibration))
    state = {k: v for k, v in policy.state_dict().items() if not k.startswith("command_map.")}
    out.load_state_dict(state, strict=False)
    return out.eval()


def load_exported(path: pathlib.Path) -> WalkPolicy:
    """The ``WalkPolicy`` inside an exported walk.pt (its map, trim and gait network)."""
    state = torch.jit.load(str(path), map_location="cpu").state_dict()
    config = cmap.CommandMapConfig()
    tables = state["command_map.tables"].transpose(1, 2).numpy()
    policy = WalkPolicy(cmap.CommandMap(tables, np.asarray(config.alpha_levels),
                                        np.asarray(config.target_range), config))
    policy.load_state_dict(state)
    return policy.eval()


def recalibrate(run: Run, grid: cmap.CalibrationGrid, seed: int, stage: str, source: str,
                calibration_file: str, output: str, kept_key: str) -> None:
    """Measure ``source``'s gait over the grid again and give it the merged command map
    (cells the new measurement cannot fill keep the previous table's)."""
    t0 = time.perf_counter()
    student, previous = run.load_policy(source)
    calibration, replaced = cmap.merge_calibrations(
        cmap.calibrate(student.gait, grid, seed=seed), previous)
    run.path(calibration_file).write_text(json.dumps(calibration))
    run.save_policy(output, with_map(student, calibration), calibration)
    run.finish(stage, time.perf_counter() - t0, **{kept_key: replaced})
    print(f"{stage}: {time.perf_counter() - t0:.0f} s", flush=True)


def needs_teacher(args: Args, stages: list[str]) -> bool:
    """Whether these stages read the third-party teacher: distilling does, and so does a
    fine-tune anchored to it; starting from an exported walk.pt with --anchor init does not."""
    teacher_stages = {"distill"} | ({"finetune"} if args.anchor == "teacher" else set())
    if not args.init_from:
        teacher_stages |= {"calibrate"}
    return bool(teacher_stages & set(stages))


def configs(args: Args) -> tuple[cmap.CalibrationGrid, DaggerConfig, FinetuneConfig,
                                 cmap.TrimConfig]:
    grid = cmap.SMOKE_GRID if args.smoke else cmap.CalibrationGrid()
    trim = cmap.SMOKE_TRIM if args.smoke else cmap.TrimConfig()
    env = WalkEnvConfig()
    dagger = DaggerConfig(iterations=args.dagger_iterations,
                          steps_per_iteration=args.dagger_steps,
                          updates_per_iteration=args.dagger_updates, seed=args.seed, env=env)
    finetune_env = dataclasses.replace(env, command_delay=(0.0, args.finetune_command_delay))
    finetune = FinetuneConfig(total_steps=args.finetune_steps, num_envs=args.finetune_envs,
                              bc_coef=args.bc_coef, actor_lr=args.actor_lr, seed=args.seed,
                              env=finetune_env)
    if args.smoke:
        dagger = dataclasses.replace(dagger, iterations=2, steps_per_iteration=150,
                                     updates_per_iteration=20, batch_size=128,
                                     episode_seconds=2.0)
        finetune = dataclasses.replace(finetune, total_steps=2 * 2 * 16, num_envs=2,
                                       rollout_steps=16, value_warmup_updates=1,
                                       episode_seconds=1.0)
    return grid, dagger, finetune, trim


def learning_curve(run: Run, dagger: list[dict], finetune: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 3.8))
    if dagger:
        it = [h["iteration"] for h in dagger]
        axes[0].plot(it, [h["action_disagreement"] for h in dagger], "o-",
                     label="student-expert action MSE")
        axes[0].plot(it, [h["bc_loss"] for h in dagger], "s-", label="fit loss")
        axes[0].set_yscale("log")
        axes[0].set_xlabel("DAgger iteration")
        axes[0].legend()
        axes[0].set_title("distillation")
    if finetune:
        steps = [h["steps"] for h in finetune]
        axes[1].plot(steps, [h["episode_return"] for h in finetune], label="episode return")
        axes[1].set_xlabel("env steps")
        axes[1].set_title("fine-tune return")
        axes[2].plot(steps, [h["linear_rmse"] for h in finetune], label="linear RMSE (m/s)")
        axes[2].plot(steps, [h["bc_loss"] for h in finetune], label="BC loss")
        axes[2].set_xlabel("env steps")
        axes[2].legend()
        axes[2].set_title("fine-tune tracking / anchor")
    fig.tight_layout()
    fig.savefig(run.path("learning_curve.png"), dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.smoke and args.run_dir == Args.run_dir:
        args.run_dir = "runs/walk_smoke"
    torch.set_num_threads(args.threads)
    run = Run(args)
    stages = [s for s in args.stages.split(",") if s]
    unknown = sorted(set(stages) - set(STAGES))
    if unknown:
        raise SystemExit(f"unknown stage(s) {unknown}; choose from {list(STAGES)}")
    if args.anchor not in ("teacher", "init"):
        raise SystemExit(f"--anchor {args.anchor!r}: choose 'teacher' or 'init'")
    if args.anchor == "init" and not args.init_from:
        raise SystemExit("--anchor init anchors the fine-tune to the --init-from policy: "
                         "give --init-from models/walk.pt (or another exported walk.pt)")
    teacher = TeacherPolicy(args.teacher) if needs_teacher(args, stages) else None
    grid, dagger_cfg, finetune_cfg, trim_cfg = configs(args)
    command = "python scripts/train_walk.py " + " ".join(shlex.quote(a) for a in
                                                         (argv if argv is not None
                                                          else sys.argv[1:]))
    run.progress.setdefault("commands", []).append(command)
    run.save()
    dagger_history: list[dict] = []
    finetune_history: list[dict] = []

    if args.init_from and "calibrate" in stages and not run.done("calibrate"):
        # the exported policy stands in for calibrate + distill + recalibrate
        t0 = time.perf_counter()
        student = load_exported(REPO / args.init_from)
        calibration = cmap.calibrate(student.gait, grid, seed=args.seed)
        run.path("calibration_student.json").write_text(json.dumps(calibration))
        run.save_policy("student_calibrated.pt", with_map(student, calibration), calibration)
        run.finish("calibrate", time.perf_counter() - t0, init_from=args.init_from)
        print(f"calibrate {args.init_from}: {time.perf_counter() - t0:.0f} s", flush=True)

    if "calibrate" in stages and not run.done("calibrate"):
        t0 = time.perf_counter()
        calibration = cmap.calibrate(teacher.act, grid, seed=args.seed)
        run.path("calibration_teacher.json").write_text(json.dumps(calibration))
        run.finish("calibrate", time.perf_counter() - t0)
        print(f"calibrate: {time.perf_counter() - t0:.0f} s", flush=True)

    if "distill" in stages and not run.done("distill"):
        calibration = json.loads(run.path("calibration_teacher.json").read_text())
        command_map = cmap.build_command_map(calibration)
        dagger = Dagger(dagger_cfg, LowSpeedExpert(teacher, command_map), WalkPolicy(command_map))
        ckpt = run.path("dagger.pt")
        if ckpt.exists():
            dagger.load(ckpt)
            print(f"distill: resumed at iteration {dagger.iteration}", flush=True)
        while not dagger.done():
            s = dagger.run_iteration()
            dagger.save(ckpt)
            print(f"dagger {s['iteration']}: beta {s['beta']:.2f} samples {s['samples']} "
                  f"disagreement {s['action_disagreement']:.4f} fit {s['bc_loss']:.4f} "
                  f"falls {s['falls']}/{s['episodes']} rmse {s['student_linear_rmse']} "
                  f"({s['seconds']:.0f} s)", flush=True)
        run.save_policy("student_distilled.pt", dagger.student, calibration)
        run.path("dagger_history.json").write_text(dagger.history_json())
        run.finish("distill", dagger.wall_time, samples=len(dagger.data))

    if "recalibrate" in stages and not run.done("recalibrate"):
        recalibrate(run, grid, args.seed, "recalibrate", "student_distilled.pt",
                    "calibration_student.json", "student_calibrated.pt", "kept_from_teacher")

    if "finetune" in stages and not run.done("finetune"):
        student, calibration = run.load_policy("student_calibrated.pt")
        expert = (FrozenPolicyExpert(student) if args.anchor == "init"
                  else LowSpeedExpert(teacher, student.command_map))
        tuner = Finetuner(finetune_cfg, student, expert)
        ckpt = run.path("finetune.pt")
        if ckpt.exists():
            tuner.load(ckpt)
            print(f"finetune: resumed at {tuner.steps} steps", flush=True)
        tuner.train(ckpt)
        run.save_policy("student_finetuned.pt", tuner.model.policy, calibration)
        run.path("finetune_history.json").write_text(json.dumps(tuner.history))
        run.finish("finetune", tuner.wall_time, steps=tuner.steps)

    if "final" in stages and not run.done("final"):
        recalibrate(run, grid, args.seed, "final", "student_finetuned.pt",
                    "calibration_final.json", "student_final.pt", "kept_from_previous")

    if "trim" in stages and not run.done("trim"):
        t0 = time.perf_counter()
        source = next(n for n in ("student_final.pt", "student_calibrated.pt")
                      if run.path(n).exists())
        student, calibration = run.load_policy(source)
        log = cmap.trim(student, trim_cfg, seed=args.seed)
        run.path("trim_log.json").write_text(json.dumps(log, indent=1))
        run.save_policy("student_trimmed.pt", student, calibration)
        worst = [round(x["worst_mean_error"], 3) for x in log]
        run.finish("trim", time.perf_counter() - t0, source=source, worst_mean_error=worst)
        print(f"trim of {source}: worst mean error per pass {worst} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)

    for name, target in (("dagger_history.json", dagger_history),
                         ("finetune_history.json", finetune_history)):
        if run.path(name).exists():
            target.extend(json.loads(run.path(name).read_text()))
    learning_curve(run, dagger_history, finetune_history)

    if "export" in stages:
        final = next(n for n in ("student_trimmed.pt", "student_final.pt",
                                 "student_calibrated.pt") if run.path(n).exists())
        student, _ = run.load_policy(final)
        path = run.path("walk.pt") if args.smoke else (REPO / args.export).resolve()
        export_walk(student, path)
        latency = evaluate.inference_latency(load_policy_file(path).act,
                                             calls=200 if args.smoke else 5000)
        stages_done = run.progress["stages"]
        distill_s = sum(stages_done.get(s, {}).get("seconds", 0.0)
                        for s in ("calibrate", "distill", "recalibrate"))
        finetune_s = sum(stages_done.get(s, {}).get("seconds", 0.0)
                         for s in ("finetune", "final", "trim"))
        entry = {
            "provenance": PROVENANCE,
            "command": " && ".join(dict.fromkeys(run.progress["commands"])),
            "training_wall_time_s": {"distillation": round(distill_s, 1),
                                     "fine_tuning": round(finetune_s, 1),
                                     "stages": {k: round(v["seconds"], 1)
                                                for k, v in stages_done.items()}},
            "training_cpu_time_s": {k: round(v["cpu_seconds"], 1)
                                    for k, v in stages_done.items() if "cpu_seconds" in v},
            "training_machine": f"{platform.machine()}, {os.cpu_count()} cores (shared), "
                                f"torch threads {args.threads}",
            "inference_ms": {k: round(v, 4) for k, v in latency.items() if k != "calls"},
            "trained_from": final,
            "equivalent_command": "python scripts/train_walk.py --teacher "
                                  "../shared/reference/go1_joystick_teacher.onnx   (all "
                                  "stages, the defaults above)",
            "eval_command": ("python scripts/eval_walk.py --write-manifest "
                             "--out runs/walk_eval.json"),
        }
        if args.smoke:
            (run.dir / manifest.MANIFEST_NAME).unlink(missing_ok=True)
            record_walk(entry, models_dir=run.dir)
        elif path.parent == manifest.MODELS_DIR.resolve():
            record_walk(entry, name=path.name)
        else:  # a candidate to evaluate first: its entry waits beside it
            path.with_suffix(".manifest_entry.json").write_text(json.dumps(entry, indent=1))
        print(f"exported {path} ({np.round(latency['p99_ms'], 3)} ms p99)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
