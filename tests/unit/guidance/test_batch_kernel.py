"""The compiled batch kernel's own parts: its grid pairing, its modulo, its one compiled
version, its neighbour lists and its determinism."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from services.guidance import BatchPursuer, GuidanceParams, RobotSpec, batch_kernel
from services.guidance.batch import load_kernel
from tests.support.guidance import batch_command_digest

ROOT = Path(__file__).resolve().parents[3]


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.5, 20.0), st.sampled_from([1.0, 1e6]))
def test_kernel_pairs_every_circle_within_reach(seed: int, look: float, spread: float) -> None:
    """The candidate lists (from the grid) and the kernel find every circle within a row's
    look-ahead plus its enlarged radius, each once, sorted by family and index; with points
    spread over 1e8 m (more cells than the grid's table) too."""
    rng = np.random.default_rng(seed)
    n, m, k = 40, 30, 60
    x, y = rng.uniform(-50, 50, (2, n)) * spread
    obstacles = np.column_stack([rng.uniform(-50, 50, (m, 2)) * spread, rng.uniform(0, 2, m)])
    others = np.column_stack([rng.uniform(-50, 50, (k, 2)) * spread, np.full(k, 0.3)])
    others[:n, :2] = np.column_stack([x, y])  # the rows' own robots come first
    # Enlarged radius 0.5 m; the look-ahead is the sensing range (the goals are far away).
    params = GuidanceParams(sensing_range=look, safety_margin=0.3, robot_avoidance="static")
    batch = BatchPursuer([RobotSpec(f"r{i}", "vpgl", radius=0.2) for i in range(n)], params)
    poses = np.column_stack([x, y, np.zeros(n)])
    goals = np.column_stack([x + 1e9, y])
    out = batch.step(0.0, poses, goals, obstacles, others, np.arange(n))
    prow, pcol, pfam = out._context.pairs
    want = []
    for i in range(n):
        for family, circles in enumerate((obstacles, others)):
            for j in range(len(circles)):
                reach = look + circles[j, 2] + 0.5
                gap = math.hypot(circles[j, 0] - x[i], circles[j, 1] - y[i]) - reach
                if (family, j) != (1, i) and gap < -1e-9:
                    want.append((i, family, j))
                elif (family, j) != (1, i) and gap <= 1e-6:  # at the slack: either way
                    want.append(None)
    got = list(zip(prow.tolist(), pfam.tolist(), pcol.tolist(), strict=True))
    assert got == sorted(got)
    assert set(w for w in want if w is not None) <= set(got)
    assert len(got) <= len(want)


def test_mod_is_pythons_modulo() -> None:
    rng = np.random.default_rng(1)
    two_pi = 2.0 * math.pi
    edges = [0.0, two_pi, -two_pi, 2 * two_pi, -2 * two_pi, 1e-300, -1e-300, 1e5, -1e5]
    edges += [math.nextafter(e, t) for e in edges for t in (-math.inf, math.inf)]
    for a in [*rng.uniform(-13.0, 13.0, 20_000).tolist(), *edges]:
        assert batch_kernel._mod(a) == a % two_pi, a


def test_one_compiled_version_whatever_the_callers_types() -> None:
    """Integers in the parameters, Fortran-ordered or strided arrays, int32 indices: the
    batch still calls the kernel with the types `load_kernel` compiled for (a new set of
    types would cost a compilation of ~10 s in the middle of a run)."""
    load_kernel()
    params = GuidanceParams(heading_gain=3, detour_margin=1, safety_margin=1, brake_horizon=1)
    batch = BatchPursuer([RobotSpec("a", "vpgl"), RobotSpec("b", "pn")], params)
    poses = np.asfortranarray([[0.0, 0.0, 0.0], [2.0, 0.5, 3.0]])
    others = np.column_stack([poses[:, :2], [0.3, 0.3]])  # Fortran order
    velocity = np.array([[1.0, 0.0, 9.0], [-1.0, 0.0, 9.0]])[:, :2]  # strided
    for k in range(3):
        out = batch.step(
            0.1 * k,
            poses,
            np.asfortranarray([[10.0, 0.0], [-10.0, 1.0]]),
            np.asfortranarray([[5.0, 0.0, 1.0]]),
            others,
            np.arange(2, dtype=np.int32),
            other_velocity=velocity,
        )
        out.decisions(np.array([1, 0], dtype=np.int32) if k else [0])
        out.decision(1)
    assert len(batch_kernel.step.signatures) == 1
    assert len(batch_kernel.statuses.signatures) == 1


def test_batch_runs_are_bit_identical_across_runs_and_processes() -> None:
    """Lockstep runs must equal headless ones: the compiled kernel (one row after another,
    no fast-math) gives the same bits every time, in a fresh process (cached code) too."""
    here = batch_command_digest(150, 60, seed=3)
    assert batch_command_digest(150, 60, seed=3) == here
    assert batch_command_digest(150, 60, seed=4) != here
    code = "from tests.support.guidance import batch_command_digest as d; print(d(150, 60, 3))"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == here


def test_neighbour_lists_are_kept_while_valid_and_agree_with_fresh_ones() -> None:
    """Moves within the lists' margin keep them (the same arrays); the commands equal those
    of a pursuer that builds its lists afresh at every step; a move past the margin, a new
    radius or a new count of circles rebuilds them."""
    rng = np.random.default_rng(5)
    n = 80
    specs = [RobotSpec(f"r{i}", "dpgl", alpha=float(rng.uniform(-0.5, 0.5))) for i in range(n)]
    params = GuidanceParams(robot_avoidance="velocity", sensing_range=10.0)
    kept = BatchPursuer(specs, params)
    poses = np.column_stack([rng.uniform(-25, 25, (n, 2)), rng.uniform(-math.pi, math.pi, n)])
    obstacles = np.column_stack([rng.uniform(-25, 25, (20, 2)), rng.uniform(0.3, 2.0, 20)])
    velocity = np.column_stack([np.full(n, 0.5), np.zeros(n)])
    goals = np.tile([0.0, 30.0], (n, 1))
    built = []
    for k in range(12):
        poses[:, 0] += 0.05  # rows and circles 5 cm a step: 10 cm apart of the margin's 80
        others = np.column_stack([poses[:, :2], np.full(n, 0.3)])
        if k == 11:
            others[3, 2] = 0.4  # a new radius
        fresh = BatchPursuer(specs, params)  # the same state, lists built afresh
        fresh._prev_los, fresh._prev_stamp = kept._prev_los.copy(), kept._prev_stamp.copy()
        fresh._side = kept._side.copy()
        args = (k * 0.01, poses, goals, obstacles, others, np.arange(n))
        got = kept.step(*args, other_velocity=velocity)
        want = fresh.step(*args, other_velocity=velocity)
        assert got.v.tobytes() == want.v.tobytes() and got.w.tobytes() == want.w.tobytes()
        assert (got.mode_code == want.mode_code).all()
        built.append(kept._lists._built[1])
    assert all(b is built[0] for b in built[1:8])  # up to 70 cm moved between them
    assert built[8] is not built[7]  # 80 cm: at the margin (rounded past it)
    assert built[10] is built[9] is built[8]
    assert built[11] is not built[10]  # a new radius
