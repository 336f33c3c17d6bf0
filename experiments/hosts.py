"""Many processes, one sweep: ``jax.distributed`` for ``sweep`` and ``reproduce`` (and ``solve``).

Started once per host with the same command and ``--coordinator HOST:PORT --processes P
--process-id I`` (I = 0 .. P-1; process 0's host serves the coordinator), the processes form one
JAX runtime. ``--devices N`` then counts the devices of all of them (default: every device of
every process; on the CPU each process is split into N / P host devices), and each solve splits
its runs into N blocks, one per device (``cosyne_jax.devices``): each process runs the blocks on
its own devices, and after every call the blocks are gathered, so that every process holds the
whole carry and takes the same decisions. Process 0 alone reads and writes the output folder and
prints; what it read (which batches are done, a checkpoint) it sends to the others, so the folder
need not be shared. The files are those one process writes (the numbers do not depend on the
device count).

A process that dies stops the others at their next exchange (after JAX's heartbeat timeout, set
here to ``HEARTBEAT_S``): the command reports it and exits with code 1; whatever process 0 wrote
(finished batches, the checkpoint of the batch in flight) stays, and ``--resume`` finishes it.
"""

from __future__ import annotations

import argparse

import jax
import numpy as np

from physics import checks

HEARTBEAT_S = 30
_state = {"started": False}


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("several processes (one per host) as one run, via jax.distributed")
    g.add_argument("--coordinator", metavar="HOST:PORT", help="process 0's address, on every host")
    g.add_argument("--processes", type=int, help="how many processes take part")
    g.add_argument("--process-id", type=int, help="this process's number, 0 .. processes - 1")


def requested(args) -> bool:
    return any(
        getattr(args, k, None) is not None for k in ("coordinator", "processes", "process_id")
    )


def check(args) -> None:
    """Refuse a partial or inconsistent set of the three flags, before JAX starts."""
    if not requested(args):
        return
    missing = [
        f
        for f, k in (
            ("--coordinator", "coordinator"),
            ("--processes", "processes"),
            ("--process-id", "process_id"),
        )
        if getattr(args, k) is None
    ]
    if missing:
        raise ValueError(
            f"{', '.join(missing)} missing: give --coordinator, --processes and "
            "--process-id together"
        )
    host, sep, port = args.coordinator.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--coordinator must be HOST:PORT, got {args.coordinator!r}")
    checks.check_int("--processes", args.processes, minimum=1, maximum=4096)
    checks.check_int("--process-id", args.process_id, minimum=0, maximum=args.processes - 1)


def start(args) -> None:
    """Join the run (before any JAX computation); on the CPU, make this process's devices."""
    if requested(args):
        local = 1
        if getattr(args, "devices", None) not in (None, 1):
            if args.devices % args.processes:
                raise ValueError(
                    f"--devices {args.devices} must be a multiple of --processes {args.processes}"
                )
            local = args.devices // args.processes
        jax.config.update("jax_num_cpu_devices", local)
        jax.distributed.initialize(
            coordinator_address=args.coordinator,
            num_processes=args.processes,
            process_id=args.process_id,
            heartbeat_timeout_seconds=HEARTBEAT_S,
        )
        _state["started"] = True
        if getattr(args, "devices", None) in (None, 1):
            args.devices = len(jax.devices())


def started() -> bool:
    """Whether this process joined a multi-process run (``start``)."""
    return _state["started"]


def leader() -> bool:
    """Whether this process reads and writes the output (process 0, or the only one)."""
    return jax.process_index() == 0


def from_leader(value):
    """Process 0's ``value`` (a pytree of arrays, PRNG keys included) on every process."""
    if jax.process_count() == 1:
        return value
    from jax.experimental import multihost_utils

    is_key = lambda x: jax.dtypes.issubdtype(getattr(x, "dtype", np.float32), jax.dtypes.prng_key)
    impls = jax.tree.map(lambda x: jax.random.key_impl(x) if is_key(x) else None, value)
    raw = jax.tree.map(lambda x: np.asarray(jax.random.key_data(x) if is_key(x) else x), value)
    got = jax.device_get(multihost_utils.broadcast_one_to_all(raw))
    wrap = lambda x, impl: x if impl is None else jax.random.wrap_key_data(x, impl=impl)
    return jax.tree.map(wrap, got, impls, is_leaf=lambda x: x is None)


def flag(value: bool) -> bool:
    """Process 0's decision, on every process."""
    return bool(from_leader(np.asarray(bool(value))))
