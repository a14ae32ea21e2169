"""Process supervision for the node graph (what `ros2 launch` would do, without `launch`).

Each node runs as its own process in its own session (process group), so stopping a node
also stops anything it spawned. A node that dies is restarted, a bounded number of times.
Shutdown escalates SIGINT -> SIGTERM -> SIGKILL, so no process is ever left behind.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable, Collection
from dataclasses import dataclass, field

from bringup.child import send_signal, stop_processes


@dataclass
class NodeSpec:
    name: str
    argv: list[str]
    env: dict[str, str] = field(default_factory=dict)
    #: restart this node when it exits unexpectedly
    respawn: bool = True


@dataclass
class _Child:
    spec: NodeSpec
    process: subprocess.Popen
    started: float
    restarts: int = 0
    log: object | None = None


class Supervisor:
    """Start, watch and stop a set of node processes."""

    def __init__(
        self,
        specs: list[NodeSpec],
        max_restarts: int = 5,
        log_dir: str | None = None,
        logger: Callable[[str], None] = print,
        sigint_grace: float = 1.5,
        sigterm_grace: float = 1.0,
    ) -> None:
        self.specs = specs
        self.max_restarts = max_restarts
        self.log_dir = log_dir
        self.log = logger
        self.sigint_grace = sigint_grace
        self.sigterm_grace = sigterm_grace
        self.children: dict[str, _Child] = {}
        self.restart_events: list[tuple[float, str, int | None]] = []
        self.stopping = False

    # ------------------------------------------------------------------ lifecycle
    def start(self, skip: Collection[str] = ()) -> None:
        """Start every node not started yet, except those named in ``skip``."""
        for spec in self.specs:
            if spec.name not in self.children and spec.name not in skip:
                self.children[spec.name] = self._spawn(spec)

    def _spawn(self, spec: NodeSpec, restarts: int = 0) -> _Child:
        env = {**os.environ, **spec.env}
        log = None
        if self.log_dir:
            os.makedirs(self.log_dir, exist_ok=True)
            log = open(os.path.join(self.log_dir, f"{spec.name}.log"), "ab")  # noqa: SIM115
        process = subprocess.Popen(
            spec.argv,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=log if log else None,
            stderr=subprocess.STDOUT if log else None,
            start_new_session=True,
        )
        return _Child(spec, process, time.monotonic(), restarts, log)

    def poll(self) -> list[str]:
        """Restart dead respawnable nodes; returns the names of nodes that died this poll."""
        died = []
        if self.stopping:
            return died
        for name, child in list(self.children.items()):
            code = child.process.poll()
            if code is None:
                continue
            died.append(name)
            if not child.spec.respawn:
                continue
            if child.restarts >= self.max_restarts:
                if child.restarts == self.max_restarts:
                    self.log(f"[supervisor] {name} exited with {code}; restart limit "
                             f"({self.max_restarts}) reached, leaving it down")
                    child.restarts += 1
                continue
            self.log(f"[supervisor] {name} exited with {code}; restarting "
                     f"({child.restarts + 1}/{self.max_restarts})")
            self.restart_events.append((time.monotonic(), name, code))
            self.children[name] = self._spawn(child.spec, child.restarts + 1)
        return died

    def alive(self, name: str) -> bool:
        child = self.children.get(name)
        return child is not None and child.process.poll() is None

    def pid(self, name: str) -> int | None:
        child = self.children.get(name)
        return None if child is None else child.process.pid

    def stop(self) -> dict[str, int | None]:
        """Stop every node: SIGINT, then SIGTERM, then SIGKILL to the whole process group."""
        self.stopping = True
        stop_processes([c.process for c in self.children.values()],
                       grace=(self.sigint_grace, self.sigterm_grace, 1.0), whole_group=True)
        # Reap stragglers in the groups (children of a node that outlived it).
        for child in self.children.values():
            send_signal(child.process, signal.SIGKILL, whole_group=True)
            if child.log:
                child.log.close()
        return {name: c.process.poll() for name, c in self.children.items()}
