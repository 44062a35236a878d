"""Start, watch and stop one firefight graph (`ros2_ws/launch.py` is its command line; tests use it
directly).

    graph = Graph(GraphConfig(suite="static", seed=0, policy="scripted", composed=False, domain_id=42))
    graph.start()                   # 1 sim + 1 CCA + M bases + N UAVs, one process each (or one in all)
    result = graph.wait()           # the simulator's metrics and the transport's figures
    graph.stop()                    # SIGINT to every node, then SIGTERM, then SIGKILL; none is left

Every node gets the run's params file (the standard ROS 2 format, written from ros2_ws/params.yaml
with this run's values) through `--ros-args --params-file`, the run's `ROS_DOMAIN_ID` and
`ROS_AUTOMATIC_DISCOVERY_RANGE` (LOCALHOST unless told otherwise: no traffic leaves the machine),
and its own session, so a Ctrl-C reaches the launcher, which stops the nodes in order. Each node
also dies with the launcher (`FIREFIGHT_PARENT_PID`, firefight_ros/run.py), so a killed launcher
leaves no orphan. Logs go to `<run_dir>/logs/<node>.log`.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from firefight_msgs_json.topics import NAMESPACE
from sim_node.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
TEMPLATE = REPO / "ros2_ws" / "params.yaml"
MODULES = {"sim": "sim_node.node", "cca": "command_center_node.node", "ba": "base_node.node",
           "uav": "uav_node.node"}
DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "SYSTEM_DEFAULT", "OFF")


class GraphError(RuntimeError):
    """The graph could not run its episode; the message says which node and why."""


@dataclass
class GraphConfig:
    suite: str = "static"
    scenario_file: str | None = None
    seed: int = 0
    policy: str = "scripted"         # scripted, random or a policy folder
    sample: bool = False
    composed: bool = False
    mode: str = "lockstep"
    lockstep_timeout_s: float = 5.0
    realtime_factor: float = 1.0
    start_timeout_s: float = 120.0
    trace_file: str | None = None
    inject_file: str | None = None    # injections applied at their steps (as `firefight sim --inject`)
    domain_id: int | None = None      # None: ROS_DOMAIN_ID if set, else one derived from the process id
    discovery_range: str = "LOCALHOST"
    log_level: str = "info"
    use_sim_time: bool | None = None  # the agents'; None: ros2_ws/params.yaml's (false)
    run_dir: str | None = None        # None: a temporary folder, removed by `cleanup` unless a node failed


def method_label(policy: str, sample: bool) -> str:
    """The method name `firefight sim` gives the same policies (firefight/evaluation/methods.py)."""
    if policy in ("scripted", "random"):
        return policy
    return "hmappo_sample" if sample else "hmappo"


DOMAIN_LOCKS = Path(tempfile.gettempdir()) / "firefight-ros-domains"


def lease_domain_id(preferred: int):
    """The first ROS domain of 1..100 from `preferred` on that no other process on this machine has
    leased: an exclusive flock on <tmp>/firefight-ros-domains/<id>.lock, held while the returned
    file stays open (the kernel drops it when the holder exits, however it exits). Two runs, two
    test processes or two tests of one process, never get the same domain. (id, open file)."""
    import fcntl
    DOMAIN_LOCKS.mkdir(mode=0o1777, parents=True, exist_ok=True)
    for k in range(100):
        domain = 1 + (preferred - 1 + k) % 100
        lock = open(DOMAIN_LOCKS / f"{domain}.lock", "a")
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        return domain, lock
    raise GraphError(f"every ROS domain 1..100 is leased by another firefight run on this machine ({DOMAIN_LOCKS})")


def pick_domain_id() -> int:
    """A domain of its own: 1..100 (Fast DDS's ports for ids above 101 reach the ephemeral range)."""
    env = os.environ.get("ROS_DOMAIN_ID")
    return int(env) if env else 1 + os.getpid() % 100


class Graph:
    def __init__(self, cfg: GraphConfig):
        if cfg.discovery_range not in DISCOVERY_RANGES:
            raise GraphError(f"discovery range {cfg.discovery_range!r}: expected one of {', '.join(DISCOVERY_RANGES)}")
        self.cfg = cfg
        self.scenario = load_scenario(path=cfg.scenario_file) if cfg.scenario_file else load_scenario(cfg.suite)
        self.domain_lease = None  # held while the graph runs, when the domain is one of its own
        if cfg.domain_id is not None or os.environ.get("ROS_DOMAIN_ID"):
            self.domain_id = cfg.domain_id if cfg.domain_id is not None else pick_domain_id()
        else:  # the process id's domain, or the next one no other run on this machine holds
            self.domain_id, self.domain_lease = lease_domain_id(pick_domain_id())
        if not 0 <= self.domain_id <= 232:
            raise GraphError(f"ROS_DOMAIN_ID {self.domain_id}: expected 0..232")
        self.temporary = cfg.run_dir is None
        self.run_dir = Path(cfg.run_dir or tempfile.mkdtemp(prefix="firefight-graph-")).resolve()
        (self.run_dir / "logs").mkdir(parents=True, exist_ok=True)
        self.params_file = self.run_dir / "params.yaml"
        self.result_file = self.run_dir / "result.json"
        self.result_file.unlink(missing_ok=True)
        self.names = (["sim", "cca"] + [f"ba_{j}" for j in range(self.scenario.n_bases)]
                      + [f"uav_{i}" for i in range(self.scenario.n_uavs)])
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, object] = {}
        self.write_params()

    # ------------------------------------------------------------------ configuration
    def params(self) -> dict:
        """The run's parameters: ros2_ws/params.yaml with this run's values, a section per node."""
        template = yaml.safe_load(TEMPLATE.read_text())
        cfg = self.cfg
        shared = dict(template["/**"]["ros__parameters"])
        shared.update(suite=self.scenario.name if not cfg.scenario_file else cfg.suite,
                      scenario_file=str(Path(cfg.scenario_file).resolve()) if cfg.scenario_file else "",
                      policy=cfg.policy if cfg.policy in ("scripted", "random") else str(Path(cfg.policy).resolve()),
                      sample=bool(cfg.sample))
        sim = dict(template[f"{NAMESPACE}/sim"]["ros__parameters"])
        sim.update(seed=int(cfg.seed), mode=cfg.mode, lockstep_timeout_s=float(cfg.lockstep_timeout_s),
                   realtime_factor=float(cfg.realtime_factor), start_timeout_s=float(cfg.start_timeout_s),
                   trace_file=str(Path(cfg.trace_file).resolve()) if cfg.trace_file else "",
                   inject_file=str(Path(cfg.inject_file).resolve()) if cfg.inject_file else "",
                   result_file=str(self.result_file), method=method_label(cfg.policy, cfg.sample),
                   exit_when_done=True)
        out = {"/**": {"ros__parameters": shared}, f"{NAMESPACE}/sim": {"ros__parameters": sim},
               f"{NAMESPACE}/cca": {"ros__parameters": dict(template[f"{NAMESPACE}/cca"]["ros__parameters"])}}
        ba = dict(template[f"{NAMESPACE}/ba_0"]["ros__parameters"])
        ua = dict(template[f"{NAMESPACE}/uav_0"]["ros__parameters"])
        if cfg.use_sim_time is not None:
            for section in (ba, ua, out[f"{NAMESPACE}/cca"]["ros__parameters"]):
                section["use_sim_time"] = bool(cfg.use_sim_time)
        for j in range(self.scenario.n_bases):
            out[f"{NAMESPACE}/ba_{j}"] = {"ros__parameters": {**ba, "base_id": j}}
        for i in range(self.scenario.n_uavs):
            out[f"{NAMESPACE}/uav_{i}"] = {"ros__parameters": {**ua, "uav_id": i}}
        return out

    def write_params(self) -> None:
        header = ("# Written by ros2_ws/launch.py for one run (standard ROS 2 params-file format):\n"
                  "# ros2_ws/params.yaml with this run's values.\n")
        self.params_file.write_text(header + yaml.safe_dump(self.params(), sort_keys=False))

    def env(self) -> dict:
        env = dict(os.environ)
        env.update(ROS_DOMAIN_ID=str(self.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE=self.cfg.discovery_range,
                   ROS_LOG_DIR=str(self.run_dir / "logs" / "ros"), PYTHONUNBUFFERED="1",
                   RCUTILS_COLORIZED_OUTPUT="0", FIREFIGHT_PARENT_PID=str(os.getpid()))
        env.setdefault("NUMBA_CACHE_DIR", str(REPO / ".numba_cache"))
        return env

    def _log_args(self, names) -> list[str]:
        out = []
        for name in names:
            out += ["--log-level", f"{NAMESPACE.strip('/')}.{name}:={self.cfg.log_level}"]
        return out

    def command(self, name: str) -> list[str]:
        """The command line of one process: a node, or the container of them all."""
        ros = ["--ros-args", "--params-file", str(self.params_file)]
        if name == "container":
            where = ["--scenario", str(Path(self.cfg.scenario_file).resolve())] if self.cfg.scenario_file else [
                "--suite", self.scenario.name]
            return [sys.executable, "-m", "firefight_ros.container", *where, *ros, *self._log_args(self.names)]
        module = MODULES[name.split("_")[0]]
        return [sys.executable, "-m", module, *ros, "-r", f"__node:={name}", "-r", f"__ns:={NAMESPACE}",
                *self._log_args([name])]

    # ------------------------------------------------------------------ processes
    def processes(self) -> list[str]:
        return ["container"] if self.cfg.composed else list(self.names)

    def spawn(self, name: str) -> subprocess.Popen:
        log = open(self.run_dir / "logs" / f"{name}.log", "a")
        self.logs[name] = log
        proc = subprocess.Popen(self.command(name), stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                env=self.env(), cwd=str(REPO), start_new_session=True)
        self.procs[name] = proc
        return proc

    def warm_kernels(self) -> float:
        """Compile (or load from NUMBA_CACHE_DIR) the simulator's and the agents' kernels here, once,
        before 15 processes would each compile them at the same time on a fresh machine. Seconds."""
        t0 = time.monotonic()
        os.environ.setdefault("NUMBA_CACHE_DIR", str(REPO / ".numba_cache"))
        from firefight.runtime.env import HierarchicalEnv
        from firefight.runtime.runner import scripted
        env = HierarchicalEnv(self.scenario)
        env.use(scripted(env.caps).policies, True)
        env.reset(self.cfg.seed)
        for level in ("cca", "ba", "ua"):
            agents = env.agents[level]
            env.act(level, {t.agent: agents[t.agent].choose(t) for t in env.observe(level)})
        return time.monotonic() - t0

    def start(self) -> None:
        self.warmup_s = self.warm_kernels()
        self.started_unix = time.time()
        # the simulator last: every agent is already discovering when it starts to wait for them
        for name in sorted(self.processes(), key=lambda n: n == "sim"):
            self.spawn(name)

    def pids(self) -> dict[str, int]:
        return {n: p.pid for n, p in self.procs.items()}

    def alive(self) -> list[str]:
        return [n for n, p in self.procs.items() if p.poll() is None]

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        proc = self.procs[name]
        if proc.poll() is None:
            proc.send_signal(sig)
            proc.wait(10)

    def restart(self, name: str) -> subprocess.Popen:
        self.kill(name)
        return self.spawn(name)

    def driver(self) -> str:
        """The process whose exit ends the episode."""
        return "container" if self.cfg.composed else "sim"

    def failed_nodes(self) -> list[tuple[str, int]]:
        """Nodes that exited on their own while the episode runs (not the driver finishing)."""
        return [(n, p.returncode) for n, p in self.procs.items()
                if p.poll() is not None and not (n == self.driver() and p.returncode == 0)]

    def wait(self, timeout_s: float | None = None, on_tick=None) -> dict:
        """Until the driver ends its episode; raises GraphError if a node fails first."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        driver = self.procs[self.driver()]
        while driver.poll() is None:
            failed = [(n, rc) for n, rc in self.failed_nodes() if n != self.driver()]
            if failed:
                raise GraphError(self._failure(failed))
            if deadline is not None and time.monotonic() > deadline:
                raise GraphError(f"the episode did not end within {timeout_s:.0f} s; logs in {self.run_dir / 'logs'}")
            if on_tick is not None:
                on_tick()
            else:
                time.sleep(0.1)
        self.rss = self.rss_mb()
        if driver.returncode != 0 or not self.result_file.exists():
            raise GraphError(self._failure([(self.driver(), driver.returncode)]))
        import json
        result = json.loads(self.result_file.read_text())
        g = result["graph"]
        # start-up: the first process spawned -> the simulator saw every node matched and began
        g.update(startup_s=g.pop("episode_started_unix") - self.started_unix, warmup_s=self.warmup_s,
                 processes=len(self.procs),
                 composed=self.cfg.composed, domain_id=self.domain_id, rss_mb=self.rss,
                 rss_mb_total=sum(self.rss.values()))
        return result

    def rss_mb(self) -> dict[str, float]:
        """Resident memory of each live process now (MB; /proc)."""
        out = {}
        for name, proc in self.procs.items():
            try:
                status = Path(f"/proc/{proc.pid}/status").read_text()
            except OSError:
                continue
            for line in status.splitlines():
                if line.startswith("VmRSS:"):
                    out[name] = int(line.split()[1]) / 1024
        return out

    def log_tail(self, name: str, lines: int = 15) -> str:
        try:
            text = (self.run_dir / "logs" / f"{name}.log").read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])

    def _failure(self, failed) -> str:
        parts = []
        for name, rc in failed:
            parts.append(f"{name} exited with status {rc}:\n{self.log_tail(name)}")
        return "\n".join(parts) + f"\n(logs in {self.run_dir / 'logs'})"

    def stop(self, grace_s: float = 5.0) -> None:
        """Stop every process: SIGINT (rclpy shuts down cleanly), then SIGTERM, then SIGKILL."""
        for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            live = [p for p in self.procs.values() if p.poll() is None]
            if not live:
                break
            for p in live:
                try:
                    p.send_signal(sig)
                except ProcessLookupError:
                    pass
            end = time.monotonic() + wait_s
            for p in live:
                try:
                    p.wait(max(0.0, end - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for log in self.logs.values():
            log.close()
        if self.domain_lease is not None:
            self.domain_lease.close()
            self.domain_lease = None

    def cleanup(self) -> None:
        """Remove a temporary run folder."""
        if self.temporary:
            shutil.rmtree(self.run_dir, ignore_errors=True)
