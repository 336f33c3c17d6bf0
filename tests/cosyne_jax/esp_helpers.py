"""Shared by the ESP tests (test_esp.py, test_esp_lesion.py): a small ESP, compiled once, and one
generation's ask and tell."""

import collections
import functools

import jax
import jax.numpy as jnp

from cosyne_jax import esp
from physics import tasks

TASK_1A, TASK_1B = tasks.make("1a"), tasks.make("1b")
ESP_1A, NET_1A = esp.make(TASK_1A)


def small(task=TASK_1B, **options):
    """A small ESP for tests of the operators: n = 8 (nb = 2), P = 80, 3 of 6 slots active, b 3."""
    options = {"subpop_size": 8, "max_units": 6, "initial_units": 3, "burst_threshold": 3,
               **options}  # fmt: skip
    return esp.make(task, **options)


TELL_TRACES = collections.Counter()  # strategy -> times its jitted tell was traced


@functools.cache
def jitted(strategy):
    """(init, ask, tell) compiled once per strategy (it is hashable); tell counts its traces."""

    def tell(key, state, population, fitness, hparams):
        TELL_TRACES[strategy] += 1
        return strategy.tell(key, state, population, fitness, hparams)

    return jax.jit(strategy.init), jax.jit(strategy.ask), jax.jit(tell)


FR, FR_NET = small()  # FR: gene [3 inputs | 6 recurrent]; the used genes are the first 6
HP = FR.default_params()


def start(strategy=FR, hp=None):
    return jitted(strategy)[0](jax.random.key(0), strategy.default_params() if hp is None else hp)


def told(strategy, state, fitness, key=1, hp=None):
    """One generation: ask, then tell `fitness` (-inf where a row is not evaluated)."""
    _, ask, tell = jitted(strategy)
    hp = strategy.default_params() if hp is None else hp
    pop, state = ask(jax.random.key(100 + key), state, hp)
    fitness = jnp.where(state.evaluate, jnp.asarray(fitness, jnp.float32), -jnp.inf)
    return tell(jax.random.key(key), state, pop, fitness, hp)


def constant_fitness(strategy, value=5.0):
    return jnp.full((strategy.population_size,), value)
