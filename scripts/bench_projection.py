"""Benchmark the projection solver against SciPy's SLSQP and pytorch-kinematics' IK.

    python scripts/bench_projection.py                    # both robots, defaults below
    python scripts/bench_projection.py --robots planar3 --planar 2000
    python scripts/bench_projection.py --load             # quiet, then with one core busy
    python scripts/bench_projection.py --collision        # jaco7 in the bookshelf, collision-free goals

One seeded set of random problems per robot, all methods in this process:
- metriclearn.project (the global solver);
- scipy.optimize.minimize(method="SLSQP") seeded at q_start, what most users would write:
  analytic gradients, the limited joints' limits as bounds, NumPy forward kinematics (so that
  its time is SLSQP's, not the per-call overhead of a torch model), ftol 1e-10;
- pytorch-kinematics' PseudoInverseIK (position only) from many random retries, keeping the
  converged, within-limits solution that is cheapest under the metric.

Metrics: random eigenvectors and eigenvalues log-uniform up to a condition number of 1e3 (a
third of them exactly 1e3), ||M||_F = 1; starts uniform within the limits; targets half from
uniform configurations (interior), half from nearly straight arms (near the boundary).
Per method: the feasible rate (|end effector - target| <= 1e-8 m, within limits), the rate at
the best known optimum (1e-6 relative; the best over all methods and, for planar3, a ten
times denser curve search, for jaco7 a 512-start search on a subset), problems per second,
and the ratio to SLSQP's problems per second; for metriclearn.project also the
quality-matched ratio: if one SLSQP start reaches the best known optimum with rate p, it takes
k = ceil(ln(1 - r) / ln(1 - p)) independent starts to match our rate r, and the ratio is k times
SLSQP's time per start over our time per problem. metriclearn.project and SLSQP alternate for
--rounds rounds (SLSQP on a third of its problems each), and the ratio of each round is printed:
the machine's speed drifts within a run. For jaco7, project also runs with other numbers of
starts (--starts), the trade-off between agreement with the reference and speed. project also
runs with a fraction of the targets (--unreachable, 0.3) moved beyond the robot's reach: its
rate against the all-reachable one, and how far above the least possible residual
(|target| - reach bound) those answers are. project runs on --threads torch threads (1, its
default). With --load every timing is repeated while another process spins on one core (a
shared machine), and the table gives quiet and loaded rates and ratios side by side.

--collision N (10,000 by default) benchmarks goals clear of the jaco7 bookshelf scene instead:
starts clear of it, targets inside its compartments, the same random metrics. It reports how
many unconstrained optima collide; the collision-free projection's rate against the
unconstrained one in the same run (wall and CPU time), its answers judged afresh (colliding answers marked
feasible: the target is 0); its agreement with a 512-start collision-free reference on
--reference problems; and SLSQP from q_start with the same constraints (the target, the
limits, every clearance >= 0 with its Jacobian) on --slsqp problems, raw and quality-matched;
and Kinova's meshes (`mesh_clearance`, FCL, fingers closed) at every feasible answer of the fitted
proxy and of the four link-point capsules it replaced, with the share of targets each cannot serve.
The documented run is `--collision --slsqp 60` (10,000 problems); it prints its wall time and the
machine's load averages. For development, `--collision 500 --reference 100 --slsqp 20`.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import multiprocessing
import os
import statistics
import time

import numpy as np
import pytorch_kinematics as pk
import torch
from scipy.optimize import minimize
from tqdm import tqdm

import metriclearn
from metriclearn.constraints import EndEffectorPosition
from metriclearn.constraints.clearance import Clearance
from metriclearn.geometry.scene import SCENES
from metriclearn.model.choice_model import squared_distance
from metriclearn.projection.quality_matched import quality_matched_ratio, starts_to_match
from metriclearn.robots.kinematics import serial_joints
from metriclearn.robots.mesh_clearance import mesh_clearance

FEASIBLE_TOL = 1e-8
OPTIMUM_RTOL = 1e-6


def random_metrics(n: int, d: int, g: torch.Generator, max_condition: float = 1e3) -> torch.Tensor:
    """SPD metrics: random axes, eigenvalues log-uniform up to `max_condition` (a third exactly), ||M||_F = 1."""
    axes, _ = torch.linalg.qr(torch.randn(n, d, d, generator=g, dtype=torch.float64))
    condition = torch.exp(torch.rand(n, generator=g, dtype=torch.float64) * math.log(max_condition))
    condition[: n // 3] = max_condition
    logs = torch.rand(n, d, generator=g, dtype=torch.float64)
    logs = (logs - logs.amin(-1, keepdim=True)) / (logs.amax(-1, keepdim=True) - logs.amin(-1, keepdim=True))
    m = axes @ torch.diag_embed(torch.exp(logs * torch.log(condition)[:, None])) @ axes.mT
    m = (m + m.mT) / 2
    return m / torch.linalg.matrix_norm(m)[:, None, None]


def random_problems(robot, n: int, seed: int):
    """(M, q_start, target): half the targets interior, half from nearly straight arms."""
    g = torch.Generator().manual_seed(seed)
    metric, q_start = random_metrics(n, robot.dof, g), robot.sample(n, g)
    q = robot.sample(n, g)
    straight = (~robot.continuous) & (torch.arange(robot.dof) > 0)
    jitter = (torch.rand(n, robot.dof, generator=g, dtype=torch.float64) - 0.5) * 0.4
    near_boundary = (torch.arange(n) % 2 == 1)[:, None] & straight
    q = torch.where(near_boundary, math.pi + jitter, q)
    return metric, q_start, robot.end_effector(q)


def wrapped_cost(robot, metric, q_start, q) -> torch.Tensor:
    return squared_distance(q, q_start, metric, robot.continuous)


def feasible(robot, q, target) -> torch.Tensor:
    return (
        ((robot.end_effector(q) - target).norm(dim=-1) <= FEASIBLE_TOL)
        & robot.within_limits(q)
        & torch.isfinite(q).all(-1)
    )


class NumpyChain:
    """Position and Jacobian of the robot's serial chain in NumPy, from its joint table."""

    def __init__(self, robot):
        moving, tip = serial_joints(robot)
        self.origins = [origin.numpy() for origin in moving]
        self.tip = tip.numpy()[:3, 3]
        self.k = robot.workspace_dim

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        frame = np.eye(4)
        axes, points = [], []
        for origin, angle in zip(self.origins, q):
            frame = frame @ origin
            axes.append(frame[:3, 2].copy())
            points.append(frame[:3, 3].copy())
            c, s = math.cos(angle), math.sin(angle)
            x, y = frame[:3, 0].copy(), frame[:3, 1].copy()
            frame[:3, 0], frame[:3, 1] = x * c + y * s, y * c - x * s
        tip = frame[:3, 3] + frame[:3, :3] @ self.tip
        jac = np.cross(np.array(axes), tip - np.array(points)).T
        return tip[: self.k], jac[: self.k]


def run_slsqp(robot, metric, q_start, target) -> torch.Tensor:
    chain = NumpyChain(robot)
    periodic = robot.continuous.numpy()
    bounds = [(None, None) if p else (float(lo), float(hi)) for p, lo, hi in zip(periodic, robot.lower, robot.upper)]
    out = []
    for m, q0, t in tqdm(
        zip(metric.numpy(), q_start.numpy(), target.numpy()),
        total=len(q_start),
        desc=f"{robot.name} SLSQP",
        leave=False,
    ):

        def wrap(e, q0=q0):
            return np.where(periodic, (e + math.pi) % (2 * math.pi) - math.pi, e)

        result = minimize(
            lambda q, m=m, q0=q0: float(wrap(q - q0) @ m @ wrap(q - q0)),
            q0,
            jac=lambda q, m=m, q0=q0: 2 * m @ wrap(q - q0),
            method="SLSQP",
            bounds=bounds,
            constraints={"type": "eq", "fun": lambda q, t=t: chain(q)[0] - t, "jac": lambda q: chain(q)[1]},
            options={"ftol": 1e-10, "maxiter": 200},
        )
        out.append(result.x)
    return torch.from_numpy(np.array(out))


def run_pk_ik(robot, metric, q_start, target, retries: int, seed: int) -> torch.Tensor:
    """The cheapest converged, within-limits IK solution per problem (NaN where none)."""
    g = torch.Generator().manual_seed(seed)
    position = torch.zeros(len(target), 3, dtype=torch.float64)
    position[:, : robot.workspace_dim] = target
    ik = pk.PseudoInverseIK(
        robot.chain,
        retry_configs=robot.sample(retries, g),
        joint_limits=torch.stack([robot.lower, robot.upper], -1),
        max_iterations=60,
        pos_tolerance=1e-10,
        rot_tolerance=1e9,
        orientation_weight=0.0,
        early_stopping_no_improvement=None,
    )
    solutions = ik.solve(pk.Transform3d(pos=position, dtype=torch.float64)).solutions  # (n, retries, d)
    ok = feasible(robot, solutions, target[:, None])
    cost = torch.where(ok, wrapped_cost(robot, metric[:, None], q_start[:, None], solutions), torch.inf)
    best = solutions[torch.arange(len(target)), cost.argmin(-1)]
    return torch.where(ok.any(-1, keepdim=True), best, torch.nan)


def timed(fn):
    start = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - start


class CpuTimes:
    """Wall times as `timed` gives them, and the process's CPU time of each call in `cpu` (name -> s):
    on a loaded machine a one-thread solve's CPU time moves far less than its wall time."""

    def __init__(self):
        self.cpu: dict[str, float] = {}

    def __call__(self, name: str, fn):
        start = time.process_time()
        value, wall = timed(fn)
        self.cpu[name] = time.process_time() - start
        return value, wall


def spin() -> None:
    """Busy-loop forever on one core (the last one this process may use), as another user's job would."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {max(os.sched_getaffinity(0))})
    while True:
        pass


@contextlib.contextmanager
def busy_core():
    """A second process spinning on one core for the duration of the block, killed at its end."""
    process = multiprocessing.get_context("fork").Process(target=spin, daemon=True)
    process.start()
    try:
        time.sleep(0.5)  # let it start spinning before anything is timed
        yield
    finally:
        process.kill()
        process.join()


def beyond_reach_targets(robot, target: torch.Tensor, fraction: float, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """`target` with a seeded random `fraction` of its rows moved 1.05-1.5 times the robot's reach
    bound from the base, in their own direction; and which rows moved."""
    g = torch.Generator().manual_seed(seed)
    moved = torch.rand(len(target), generator=g, dtype=torch.float64) < fraction
    scale = robot.reach_bound * (1.05 + 0.45 * torch.rand(len(target), generator=g, dtype=torch.float64))
    far = target / target.norm(dim=-1, keepdim=True) * scale[:, None]
    return torch.where(moved[:, None], far, target), moved


def timings(
    robot,
    metric,
    q_start,
    target,
    n_slsqp: int,
    starts: list[int],
    rounds: int,
    threads: int,
    unreachable: float,
    seed: int,
) -> dict:
    """Every timed run: project and SLSQP alternating for `rounds` rounds, project with other
    n_starts (jaco7), and project with a fraction of the targets beyond reach. Answers are
    deterministic, so a second call (under load) times the same work."""
    n = len(target)
    # Our solver (all n problems) and SLSQP (a slice of its n_slsqp) take turns for `rounds`
    # rounds, and each round's ratio compares rates measured within a minute or two of each
    # other: this machine's speed drifts by up to 2x within one run.
    seconds, slsqp_parts, slsqp_seconds, ratios = [], [], 0.0, []
    for i, part in enumerate(c for c in torch.arange(n_slsqp).tensor_split(rounds) if len(c)):
        ours, t_ours = timed(
            lambda i=i: metriclearn.project(
                robot, metric, q_start, EndEffectorPosition(target), progress=i == 0, threads=threads
            )
        )
        got, t_slsqp = timed(lambda part=part: run_slsqp(robot, metric[part], q_start[part], target[part]))
        seconds.append(t_ours / n)
        slsqp_parts.append(got)
        slsqp_seconds += t_slsqp
        ratios.append((t_slsqp / len(part)) / (t_ours / n))
    variants = {}  # the multi-start trade-off: fewer or more starts than the default
    for k in starts if robot.name == "jaco7" else []:
        variants[k] = timed(
            lambda k=k: metriclearn.project(
                robot, metric, q_start, EndEffectorPosition(target), n_starts=k, threads=threads
            )
        )
    mixed = None
    if unreachable > 0:
        far, moved = beyond_reach_targets(robot, target, unreachable, seed + 2)
        answer, t_mixed = timed(
            lambda: metriclearn.project(robot, metric, q_start, EndEffectorPosition(far), threads=threads)
        )
        mixed = (far, moved, answer, t_mixed)
    return {
        "ours": ours,
        "seconds": statistics.median(seconds),
        "ratios": ratios,
        "slsqp": torch.cat(slsqp_parts),
        "slsqp_seconds": slsqp_seconds / n_slsqp,
        "variants": variants,
        "mixed": mixed,
    }


def bench(
    robot_name: str,
    n: int,
    n_slsqp: int,
    n_ik: int,
    n_reference: int,
    retries: int,
    seed: int,
    starts: list[int],
    rounds: int,
    threads: int,
    unreachable: float,
    load: bool,
) -> list[str]:
    robot = metriclearn.robots.load(robot_name)
    metric, q_start, target = random_problems(robot, n, seed)
    runs = {"quiet": timings(robot, metric, q_start, target, n_slsqp, starts, rounds, threads, unreachable, seed)}
    if load:
        with busy_core():
            runs["loaded"] = timings(
                robot, metric, q_start, target, n_slsqp, starts, rounds, threads, unreachable, seed
            )
    quiet = runs["quiet"]
    ours = quiet["ours"]
    sub = slice(0, n_slsqp)
    rows = {"metriclearn.project": (ours.q, slice(None), {k: r["seconds"] for k, r in runs.items()})}
    for k, (variant, _) in quiet["variants"].items():
        rows[f"metriclearn.project, n_starts={k}"] = (
            variant.q,
            slice(None),
            {name: r["variants"][k][1] / n for name, r in runs.items()},
        )
    rows["SLSQP from q_start"] = (quiet["slsqp"], sub, {k: r["slsqp_seconds"] for k, r in runs.items()})
    ik_sub = slice(0, n_ik)
    ik, t_ik = timed(lambda: run_pk_ik(robot, metric[ik_sub], q_start[ik_sub], target[ik_sub], retries, seed + 1))
    rows[f"pytorch-kinematics IK, {retries} retries"] = (ik, ik_sub, {"quiet": t_ik / n_ik})

    # The best known optimum: every method, plus a reference search.
    best = torch.where(ours.feasible, ours.cost, torch.inf)
    extra = []
    if robot_name == "planar3":
        dense = metriclearn.project(robot, metric, q_start, EndEffectorPosition(target), samples=320, keep=8)
        best = torch.minimum(best, torch.where(dense.feasible, dense.cost, torch.inf))
    else:
        ref = slice(0, n_reference)
        reference = metriclearn.project(
            robot, metric[ref], q_start[ref], EndEffectorPosition(target[ref]), n_starts=512, progress=True
        )
        best[ref] = torch.minimum(best[ref], torch.where(reference.feasible, reference.cost, torch.inf))
        for label, result in [("metriclearn.project", ours)] + [
            (f"n_starts={k}", v) for k, (v, _) in quiet["variants"].items()
        ]:
            agree = (
                (result.cost[ref] <= reference.cost[ref] * (1 + OPTIMUM_RTOL) + 1e-12)[reference.feasible]
                .float()
                .mean()
            )
            extra.append(
                f"- {label}: agreement with a 512-start search on the first {n_reference} problems: {100 * float(agree):.2f}%"
            )
    residual = (robot.end_effector(ours.q) - target).norm(dim=-1)[ours.feasible].max()
    extra.append(
        f"- metriclearn.project: largest end-effector residual {float(residual):.1e} m; infeasible {int((~ours.feasible).sum())} of {n}"
    )
    for name, run in runs.items():
        ratios = run["ratios"]
        extra.append(
            f"- {name}: metriclearn.project vs SLSQP in {len(ratios)} alternating rounds: {', '.join(f'{r:,.1f}x' for r in ratios)} "
            f"(median {statistics.median(ratios):,.1f}x); the table's problems/s are medians over rounds and its ratios against SLSQP's overall rate"
        )
        if run["mixed"] is not None:
            far, moved, answer, t_mixed = run["mixed"]
            # |target| - reach_bound bounds every configuration's residual from below (planar3: the stretched arm's, exactly).
            excess = ((robot.end_effector(answer.q) - far).norm(dim=-1) - (far.norm(dim=-1) - robot.reach_bound))[moved]
            extra.append(
                f"- {name}: {100 * float(moved.double().mean()):.0f}% of the targets moved beyond reach: {n / t_mixed:,.0f} problems/s against "
                f"{1 / run['seconds']:,.0f}/s with all reachable ({run['seconds'] * n / t_mixed:.2f}x its rate); feasible among them "
                f"{int(answer.feasible[moved].sum())}, residual above its lower bound |target| - reach bound (exact for planar3) at most {float(excess.max()):.1e} m; "
                f"feasible among the others {int(answer.feasible[~moved].sum())} of {int((~moved).sum())}"
            )
    for q, where, _ in rows.values():
        ok = feasible(robot, q, target[where])
        cost = torch.where(ok, wrapped_cost(robot, metric[where], q_start[where], q), torch.inf)
        best[where] = torch.minimum(best[where], cost)

    names = list(runs)
    header = " | ".join(f"{name}: problems/s | vs SLSQP | vs k x SLSQP" for name in names)
    lines = [
        f"### {robot_name} ({n} problems; SLSQP on {n_slsqp}, IK on {n_ik}; project on {threads} torch thread(s))",
        "",
        f"| method | feasible | at best known optimum | SLSQP starts to match (k) | {header} |",
        "|---|---|---|---|" + "---|---|---|" * len(names),
    ]
    summary = {}
    for name, (q, where, seconds) in rows.items():
        ok = feasible(robot, q, target[where])
        cost = torch.where(ok, wrapped_cost(robot, metric[where], q_start[where], q), torch.inf)
        at_best = cost <= best[where] * (1 + OPTIMUM_RTOL) + 1e-12
        summary[name] = (
            float(ok.double().mean()),
            float(at_best.double().mean()),
            len(at_best),
            {k: 1 / t for k, t in seconds.items()},
        )
    _, p_slsqp, _, slsqp_rates = summary["SLSQP from q_start"]
    for name, (ok, at_best, count, rates) in summary.items():
        k = starts_to_match(p_slsqp, at_best, count) if name.startswith("metriclearn.project") else None
        cells = [
            f"{100 * ok:.2f}%",
            f"{100 * at_best:.2f}%",
            "" if k is None else "inf (SLSQP never reaches it)" if math.isinf(k) else f"{k:,.0f}",
        ]
        for run in names:
            if run not in rates:
                cells += ["", "", ""]
                continue
            rate, slsqp_rate = rates[run], slsqp_rates[run]
            matched = (
                ""
                if k is None
                else "inf"
                if math.isinf(k)
                else f"{quality_matched_ratio(k, seconds_per_problem=1 / rate, seconds_per_start=1 / slsqp_rate):,.1f}x"
            )
            cells += [f"{rate:,.0f}", f"{rate / slsqp_rate:,.1f}x", matched]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines + [""] + extra + [""]


def shelf_problems(n: int, seed: int):
    """jaco7 in the bookshelf: starts uniform within the limits and clear of the scene, targets
    uniform inside the compartments at least 4 cm from every board, random metrics."""
    robot, shelf = metriclearn.robots.load("jaco7"), SCENES["bookshelf"]()
    rule = Clearance(robot, shelf)
    g = torch.Generator().manual_seed(seed)
    starts = torch.cat([q[~rule.collides(q)] for q in (robot.sample(n, g) for _ in range(4))])[:n]
    low, high = (
        torch.tensor([0.62, -0.26, 0.1], dtype=torch.float64),
        torch.tensor([0.9, 0.26, 0.72], dtype=torch.float64),
    )
    points = low + torch.rand(8 * n, 3, generator=g, dtype=torch.float64) * (high - low)
    room = torch.stack([o.signed_distance(points) for o in shelf.obstacles], -1).amin(-1)
    targets = points[room > 0.04][:n]
    if len(starts) < n or len(targets) < n:
        raise SystemExit(f"bench: found {len(starts)} starts and {len(targets)} targets for {n} problems")
    return robot, shelf, rule, random_metrics(n, 7, g), starts, targets


def run_slsqp_clear(robot, rule, metric, q_start, target) -> torch.Tensor:
    """SLSQP from q_start with the same constraints: the target, the limits, every clearance >= 0 (exact, with Jacobians)."""
    chain, periodic = NumpyChain(robot), robot.continuous.numpy()
    bounds = [(None, None) if p else (float(lo), float(hi)) for p, lo, hi in zip(periodic, robot.lower, robot.upper)]
    every = torch.arange(len(rule))[None]

    def clearance(q):
        h, dh = rule.selected(torch.from_numpy(q)[None], every)
        return h[0].numpy(), dh[0].numpy()

    out = []
    for m, q0, t in tqdm(
        zip(metric.numpy(), q_start.numpy(), target.numpy()),
        total=len(q_start),
        desc="jaco7 SLSQP, collision-free",
        leave=False,
    ):

        def wrap(e, q0=q0):
            return np.where(periodic, (e + math.pi) % (2 * math.pi) - math.pi, e)

        result = minimize(
            lambda q, m=m, q0=q0: float(wrap(q - q0) @ m @ wrap(q - q0)),
            q0,
            jac=lambda q, m=m, q0=q0: 2 * m @ wrap(q - q0),
            method="SLSQP",
            bounds=bounds,
            options={"ftol": 1e-10, "maxiter": 200},
            constraints=[
                {"type": "eq", "fun": lambda q, t=t: chain(q)[0] - t, "jac": lambda q: chain(q)[1]},
                {"type": "ineq", "fun": lambda q: clearance(q)[0], "jac": lambda q: clearance(q)[1]},
            ],
        )
        out.append(result.x)
    return torch.from_numpy(np.array(out))


def collision_bench(n: int, n_reference: int, n_slsqp: int, seed: int) -> list[str]:
    """The collision-free projection in the bookshelf against the unconstrained one, a 512-start
    reference and SLSQP with the same constraints."""
    robot, shelf, rule, metric, q_start, target = shelf_problems(n, seed)
    task = EndEffectorPosition(target)
    warm = slice(0, 8)  # the reach table and the caches are built once, before any timing
    metriclearn.project(
        robot, metric[warm], q_start[warm], EndEffectorPosition(target[warm]), collision_free=True, scene=shelf
    )
    # The unconstrained solve is timed before and after the collision-free one and the ratio taken
    # against their mean: the machine's speed drifts within a run.
    times = CpuTimes()
    free, t_before = times("before", lambda: metriclearn.project(robot, metric, q_start, task, progress=True))
    clear, t_clear = times(
        "clear",
        lambda: metriclearn.project(robot, metric, q_start, task, collision_free=True, scene=shelf, progress=True),
    )
    _, t_after = times("after", lambda: metriclearn.project(robot, metric, q_start, task, progress=True))
    t_free = (t_before + t_after) / 2
    cpu = times.cpu
    cpu_ratio = cpu["clear"] / ((cpu["before"] + cpu["after"]) / 2)
    hits = rule.collides(free.q) & free.feasible
    # Judged afresh: the target within FEASIBLE_TOL, the limits, and the scene's rule.
    wrong = clear.feasible & (~feasible(robot, clear.q, target) | rule.collides(clear.q))
    sub = slice(0, n_reference)
    ref = metriclearn.project(
        robot,
        metric[sub],
        q_start[sub],
        EndEffectorPosition(target[sub]),
        collision_free=True,
        scene=shelf,
        n_starts=512,
        progress=True,
    )
    agree = (clear.cost[sub] <= ref.cost * (1 + OPTIMUM_RTOL)) & clear.feasible[sub] | ~ref.feasible
    few = slice(0, n_slsqp)
    sq, t_sq = timed(lambda: run_slsqp_clear(robot, rule, metric[few], q_start[few], target[few]))
    sq_ok = feasible(robot, sq, target[few]) & (rule(sq) >= -1e-9)
    sq_cost = torch.where(sq_ok, wrapped_cost(robot, metric[few], q_start[few], sq), torch.inf)
    best = torch.minimum(torch.where(clear.feasible[few], clear.cost[few], torch.inf), sq_cost)
    best[: min(n_slsqp, n_reference)] = torch.minimum(
        best[: min(n_slsqp, n_reference)], torch.where(ref.feasible, ref.cost, torch.inf)[: min(n_slsqp, n_reference)]
    )
    at_best = lambda cost: (cost <= best * (1 + OPTIMUM_RTOL)).double().mean().item()  # noqa: E731
    ours_rate, sq_rate = at_best(torch.where(clear.feasible[few], clear.cost[few], torch.inf)), at_best(sq_cost)
    k = starts_to_match(sq_rate, ours_rate, n_slsqp)
    per_ours, per_sq = t_clear / n, t_sq / n_slsqp
    matched = "inf" if math.isinf(k) else f"{quality_matched_ratio(k, per_ours, per_sq):,.1f}x"
    reasons = status_counts(clear)
    meshes = mesh_lines(robot, shelf, clear, metric, q_start, task)
    return [
        f"jaco7 in the bookshelf: {n:,} problems (targets inside the compartments), {n_reference} with the 512-start reference, {n_slsqp} with SLSQP\n",
        "| | problems per s | feasible | colliding answers marked feasible | at best known optimum |",
        "|---|---:|---:|---:|---:|",
        f"| unconstrained project | {n / t_free:,.0f} | {free.feasible.double().mean():.2%} | {int(hits.sum()):,} collide ({hits.double().mean():.1%}) | |",
        f"| project(collision_free=True, scene=bookshelf) | {n / t_clear:,.0f} | {clear.feasible.double().mean():.2%} | {int(wrong.sum())} | {ours_rate:.2%} |",
        f"| SLSQP from q_start, same constraints | {1 / per_sq:,.1f} | {sq_ok.double().mean():.2%} | {int((~sq_ok).sum())} infeasible answers | {sq_rate:.2%} |",
        "",
        f"collision-free / unconstrained time: {t_clear / t_free:.2f}x (unconstrained {t_before:.1f} s before, {t_after:.1f} s after, "
        f"collision-free {t_clear:.1f} s); CPU time: {cpu_ratio:.2f}x (unconstrained {cpu['before']:.1f} s and "
        f"{cpu['after']:.1f} s, collision-free {cpu['clear']:.1f} s); agreement with the 512-start reference: {agree.double().mean():.2%} "
        f"({int((~agree).sum())} of {len(agree)} worse)",
        f"vs SLSQP from q_start: {per_sq / per_ours:,.1f}x faster; SLSQP starts to match our rate: k = {k}, vs k x SLSQP: {matched}",
        f"status of the collision-free answers: {reasons}",
        *meshes,
        "",
    ]


def status_counts(result) -> dict[str, int]:
    """How many answers have each `projection.STATUS`."""
    counts = torch.bincount(result.status.flatten(), minlength=len(metriclearn.projection.STATUS)).tolist()
    return {text: int(count) for text, count in zip(metriclearn.projection.STATUS, counts)}


def mesh_lines(robot, shelf, clear, metric, q_start, task) -> list[str]:
    """Kinova's meshes (`mesh_clearance`, FCL) at the feasible answers of the fitted proxy and of
    the four link-point capsules (`Robot.capsules`, the model before the proxy), and the share of
    targets each cannot serve."""
    capsules = metriclearn.robots.Robot(
        "jaco7",
        robot.joints,
        robot.end_effector_origin,
        3,
        robot.capsules,
        robot.collision_pairs,
        range(robot.dof + 2),
        robot.mesh_links,
        robot.fingers,
    )
    old = metriclearn.project(capsules, metric, q_start, task, collision_free=True, scene=shelf, progress=True)
    lines = []
    for label, result in (("fitted proxy", clear), ("four link-point capsules", old)):
        ok = result.feasible
        depth = -mesh_clearance(robot, result.q[ok], shelf).distance
        deep = depth > 1e-3
        lines.append(
            f"{label} (fingers {robot.fingers}): feasible {ok.double().mean():.2%}, cannot serve {(~ok).double().mean():.2%}"
            f" ({status_counts(result)}); mesh collisions deeper than 1 mm among the feasible answers: {int(deep.sum())}"
            f" of {int(ok.sum())} (deepest {max(float(depth.max()) if len(depth) else 0.0, 0.0) * 1000:.1f} mm)"
        )
    return lines


def load_average() -> str:
    """The machine's 1, 5 and 15 minute load averages, for the record (another user's jobs slow every timing)."""
    if not hasattr(os, "getloadavg"):
        return "load average unknown"
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["planar3", "jaco7"], choices=["planar3", "jaco7"])
    parser.add_argument("--planar", type=int, default=20000, help="planar3 problems for metriclearn.project")
    parser.add_argument("--jaco", type=int, default=2000, help="jaco7 problems for metriclearn.project")
    parser.add_argument("--slsqp", type=int, default=300, help="problems for SLSQP (a subset)")
    parser.add_argument("--ik", type=int, default=200, help="problems for pytorch-kinematics IK (a subset)")
    parser.add_argument("--reference", type=int, default=200, help="jaco7 problems for the 512-start reference")
    parser.add_argument(
        "--starts", type=int, nargs="*", default=[16, 48], help="jaco7: also run project with these n_starts"
    )
    parser.add_argument("--retries", type=int, default=64, help="IK retries per problem")
    parser.add_argument(
        "--rounds", type=int, default=3, help="alternating timing rounds of metriclearn.project and SLSQP"
    )
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch threads (metriclearn.project's `threads` option; its default is 1)",
    )
    parser.add_argument(
        "--unreachable",
        type=float,
        default=0.3,
        help="also time project with this fraction of the targets beyond reach (0: not)",
    )
    parser.add_argument(
        "--load", action="store_true", help="repeat the timings with another process spinning on one core, side by side"
    )
    parser.add_argument(
        "--collision",
        type=int,
        nargs="?",
        const=10_000,
        default=0,
        metavar="N",
        help="instead: jaco7 in the bookshelf scene, N problems (10,000), collision-free against unconstrained",
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error(f"--rounds {args.rounds}: expected at least 1")
    if args.threads < 1:
        parser.error(f"--threads {args.threads}: expected at least 1")
    if args.slsqp < 1:
        parser.error(f"--slsqp {args.slsqp}: expected at least 1 problem for the SLSQP comparison")
    if not 0 <= args.unreachable < 1:
        parser.error(f"--unreachable {args.unreachable}: expected a fraction in [0, 1)")
    torch.set_num_threads(args.threads)
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} threads, seed {args.seed}, {os.cpu_count()} cores{', loaded: one busy' if args.load else ''}; {load_average()}\n"
    )
    if args.collision:
        lines, wall = timed(
            lambda: collision_bench(
                args.collision, min(args.reference, args.collision), min(args.slsqp, args.collision), args.seed
            )
        )
        print(
            "\n".join(lines) + f"wall time of the whole collision benchmark: {wall:,.0f} s; {load_average()}",
            flush=True,
        )
        return
    for name in args.robots:
        n = args.planar if name == "planar3" else args.jaco
        lines = bench(
            name,
            n,
            min(args.slsqp, n),
            min(args.ik, n),
            min(args.reference, n),
            args.retries,
            args.seed,
            args.starts,
            args.rounds,
            args.threads,
            args.unreachable,
            args.load,
        )
        print("\n".join(lines), flush=True)


if __name__ == "__main__":
    main()
