"""The controller file (``best.json``): a network and its task, replayable without our code.

The format is documented in the README ("Controller files"); bump ``VERSION`` on any change.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from cosyne_jax import networks
from experiments.io import write_json_atomic
from physics import tasks

FORMAT = "cosyne-jax-controller"
VERSION = 1

EQUATIONS = {
    "single_layer": "y = logistic(sum_j input_output[0][j] * u[j])",
    "feed_forward": (
        "h[k] = logistic(sum_j input_hidden[k][j] * u[j]); "
        "y = logistic(sum_k hidden_output[0][k] * h[k] + output_bias[0])"
    ),
    "fully_recurrent": (
        "a[k](t) = logistic(sum_j input[k][j] * u[j](t) + sum_i recurrent[k][i] * a[i](t-1)), "
        "all units updated together from a(t-1); a(0) = 0 at the start of every episode; "
        "y = a[0](t)"
    ),
}


def describe_task(task: tasks.Task, params=None) -> dict[str, Any]:
    params = task.default_params() if params is None else params
    return {
        "name": task.name,
        "num_poles": task.num_poles,
        "state_layout": list(tasks.STATE_NAMES[: task.state_size]),
        "observation": {
            "variables": [tasks.STATE_NAMES[i] for i in task.obs_indices],
            "divisors": list(task.obs_divisors),
            "bias": task.bias,
            "scheme": task.observation,
        },
        "initial_state": [0.0, 0.0, float(task.initial_theta)] + [0.0] * (task.state_size - 3),
        "failure": {"track_limit_m": task.track_limit, "angle_limit_rad": task.angle_limit},
        "solve_steps": task.solve_steps,
        "physics": {
            "gravity": float(params.gravity),
            "cart_mass": float(params.cart_mass),
            "pole_masses": [float(v) for v in np.asarray(params.pole_masses)],
            "pole_half_lengths": [float(v) for v in np.asarray(params.pole_half_lengths)],
            "cart_friction": float(params.cart_friction),
            "pole_friction": float(params.pole_friction),
            "rk4_step_s": float(params.tau),
            "rk4_steps_per_decision": 2,
        },
    }


def to_dict(
    network, weights, task: tasks.Task, extra: dict | None = None, params=None
) -> dict[str, Any]:
    w = np.asarray(weights, np.float64)
    mats = {k: np.asarray(v, np.float64).tolist() for k, v in network.matrices(w).items()}
    net = {
        "kind": network.kind,
        "num_inputs": network.num_inputs,
        "activation": "logistic: 1 / (1 + exp(-z))",
        "internal_biases": False,
        "equations": EQUATIONS[network.kind],
        "weights": mats,
        "flat_weights": w.tolist(),
    }
    if network.kind == "feed_forward":
        net.update(num_hidden=network.num_hidden, output_bias=network.output_bias)
    if network.kind == "fully_recurrent":
        net.update(num_units=network.num_units)
    return {
        "format": FORMAT,
        "version": VERSION,
        "task": describe_task(task, params),
        "force": {
            "rule": "F = 2 * force_mag * (y - 0.5); then if 0 <= F < min_force: F = min_force; "
            "if -min_force < F < 0: F = -min_force",
            "force_mag": task.force_mag,
            "min_force": task.min_force,
        },
        "network": net,
        **({"provenance": extra} if extra else {}),
    }


def save(path, network, weights, task, extra=None, params=None) -> None:
    write_json_atomic(path, to_dict(network, weights, task, extra, params))


def load_physics(path):
    """The physics constants a controller file records (``physics.cartpole.Params``)."""
    from physics import cartpole

    data = json.loads(Path(path).read_text())
    try:
        ph = data["task"]["physics"]
        return cartpole.Params(
            pole_masses=np.asarray(ph["pole_masses"], np.float64),
            pole_half_lengths=np.asarray(ph["pole_half_lengths"], np.float64),
            cart_mass=float(ph["cart_mass"]),
            gravity=float(ph["gravity"]),
            cart_friction=float(ph["cart_friction"]),
            pole_friction=float(ph["pole_friction"]),
            tau=float(ph["rk4_step_s"]),
        )
    except (KeyError, TypeError) as err:
        raise ValueError(f"{path}: 'task.physics' is incomplete: missing {err}") from None


def load(path) -> tuple[Any, np.ndarray, tasks.Task]:
    """Read a controller file; raise ValueError naming what is wrong."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"controller file {path} does not exist") from None
    except json.JSONDecodeError as err:
        raise ValueError(f"controller file {path} is not JSON: {err}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path}: 'format' must be {FORMAT!r}")
    if data.get("version") != VERSION:
        raise ValueError(
            f"{path}: unsupported 'version' {data.get('version')!r}; expected {VERSION}"
        )
    try:
        t = data["task"]
        obs = t["observation"]
        task = tasks.make(
            t["name"],
            observation=obs.get("scheme", "g07"),
            initial_theta=t["initial_state"][2],
            solve_steps=t["solve_steps"],
            friction=t.get("physics", {}).get("cart_friction", 0.0005) > 0,
        )
        n = data["network"]
        kind = n["kind"]
        if kind == "single_layer":
            net = networks.SingleLayer(n["num_inputs"])
        elif kind == "feed_forward":
            net = networks.FeedForward(n["num_inputs"], n["num_hidden"], n["output_bias"])
        elif kind == "fully_recurrent":
            net = networks.FullyRecurrent(n["num_inputs"], n["num_units"])
        else:
            raise ValueError(f"{path}: unknown network 'kind' {kind!r}")
        flat = n["flat_weights"]
    except KeyError as err:
        raise ValueError(f"{path}: missing field {err}") from None
    if not isinstance(flat, list) or len(flat) != net.num_weights:
        raise ValueError(f"{path}: 'flat_weights' must list {net.num_weights} numbers")
    try:
        w = np.asarray(flat, np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{path}: 'flat_weights' must be numbers") from None
    if not all(math.isfinite(v) for v in w):
        raise ValueError(f"{path}: 'flat_weights' must be finite")
    networks.check_matches_task(net, task)
    return net, w, task
