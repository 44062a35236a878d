"""The training processes and what they share (docs/training.md, workers).

Workers (`workers: 2`, one process per core): each collects its share of the environments and
computes its gradients on its own rollout; every gradient step averages the gradients over the
workers (and the ValueNorm statistics, and the statistics logged), so all hold the same weights:
synchronous data parallelism, as DD-PPO, over torch.distributed's gloo on loopback."""

from __future__ import annotations

import os
import time

import numpy as np
import torch
import torch.distributed as dist

from firefight.training.ppo import local_moments


class Team:
    """The training processes and what they share at each step. One worker (the default): no
    process group, every method the identity."""

    def __init__(self, rank: int = 0, size: int = 1):
        self.rank, self.size = rank, size

    @property
    def lead(self) -> bool:
        return self.rank == 0

    def share(self, n: int) -> slice:
        """This worker's slice of n items (environments)."""
        k = n // self.size
        return slice(self.rank * k, (self.rank + 1) * k)

    def average_gradients(self, params) -> None:
        """Every parameter's gradient averaged over the workers. A parameter no worker has a
        gradient for keeps none, so Adam skips it as it would with one worker."""
        if self.size == 1:
            return
        params = list(params)
        flat = torch.cat([p.grad.reshape(-1) if p.grad is not None else p.new_zeros(p.numel()) for p in params])
        has = torch.tensor([p.grad is not None for p in params], dtype=torch.float32)
        dist.all_reduce(flat)
        dist.all_reduce(has)
        flat /= self.size
        offset = 0
        for p, h in zip(params, has.tolist()):
            p.grad = flat[offset:offset + p.numel()].view_as(p) if h else None
            offset += p.numel()

    def moments(self, x: np.ndarray) -> tuple[int, float, float]:
        """(count, mean, mean of squares) of x over every worker's x (ValueNorm's update)."""
        if self.size == 1:
            return local_moments(x)
        t = torch.tensor([x.size, x.sum(), (x ** 2).sum()], dtype=torch.float64)
        dist.all_reduce(t)
        n, total, total_sq = t.tolist()
        return int(n), (total / n if n else 0.0), (total_sq / n if n else 0.0)

    def any(self, flag: bool) -> bool:
        if self.size == 1:
            return bool(flag)
        t = torch.tensor([float(flag)])
        dist.all_reduce(t)
        return bool(t.item() > 0)

    def gather(self, obj) -> list:
        """Every worker's obj, in rank order (small objects: statistics, pickled collectors)."""
        if self.size == 1:
            return [obj]
        out = [None] * self.size
        dist.all_gather_object(out, obj)
        return out


SOLO = Team()


def worker_seed(seed: int, rank: int) -> int:
    """A worker's seed for its own streams (sampling, mini-batches); worker 0's is the run's, so one
    worker plays exactly as before workers existed."""
    return seed if rank == 0 else int(np.random.SeedSequence([seed, rank]).generate_state(1)[0])


def run_team(size: int, train_one, args: tuple):
    """`train_one(team, *args)` in `size` processes (spawned: torch and forked threads do not mix),
    watched until all end; one failing stops the others (they would wait for it for ever). Returns
    worker 0's result."""
    ctx = torch.multiprocessing.get_context("spawn")
    results = ctx.SimpleQueue()
    ports = ctx.SimpleQueue()
    procs = [ctx.Process(target=_worker, args=(rank, size, ports, results, train_one, args), daemon=True)
             for rank in range(size)]  # daemons: they end with this process
    for proc in procs:
        proc.start()
    result = None
    while any(proc.is_alive() for proc in procs) and not any(proc.exitcode for proc in procs):
        if result is None and not results.empty():
            result = results.get()
        time.sleep(0.2)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
        proc.join()
    failed = [f"worker {rank} exit code {proc.exitcode}" for rank, proc in enumerate(procs) if proc.exitcode]
    if failed:
        raise RuntimeError(f"training workers failed: {', '.join(failed)}")
    return result if result is not None else results.get()


def _join_group(rank: int, size: int, ports) -> None:
    """Worker 0 serves the group's rendezvous store on a port the OS picks (bound, not guessed, so
    nothing else can take it in between) and tells the others through `ports`; all join over loopback."""
    os.environ["GLOO_SOCKET_IFNAME"] = "lo"  # loopback only (the project's network rule)
    if rank == 0:
        store = dist.TCPStore("127.0.0.1", 0, size, is_master=True, wait_for_workers=False)
        for _ in range(size - 1):
            ports.put(store.port)
    else:
        store = dist.TCPStore("127.0.0.1", ports.get(), size, is_master=False)
    dist.init_process_group("gloo", store=store, rank=rank, world_size=size)


def _worker(rank: int, size: int, ports, results, train_one, args: tuple) -> None:
    """One training process: joins the group over loopback, trains, worker 0 reports the result."""
    _join_group(rank, size, ports)
    try:
        result = train_one(Team(rank, size), *args)
        if rank == 0:
            results.put(result)
        # both done (worker 0 saves and exports last) before either tears the group down: a
        # worker that destroyed it while the other still held its connections was seen to abort
        # ("terminate called without an active exception", 1 run in 8 under load)
        dist.barrier()
    finally:
        dist.destroy_process_group()
