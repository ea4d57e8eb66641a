"""Small helpers shared by the engine tests."""
from __future__ import annotations

import socket

import numpy as np

from mps.step import State, Constants, step


def evolve_numpy(scene, steps, params=None):
    """The scene's state after ``steps`` reference (numpy) steps, and the constants."""
    params = params or scene.params
    c = Constants.of(params)
    g = np.asarray(scene.gravity_dir) * params.g
    st = State(scene.pos.copy(), scene.vel.copy(), np.zeros(scene.n), scene.kind.copy())
    for _ in range(steps):
        st, _ = step(st, params, c, g, scene.domain, params.dt)
    return st, c


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now (for test servers)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
