"""Benchmark `fit_batched`: B metric fits as one optimisation, against a loop of SciPy fits.

    python scripts/bench_fit.py [--replicates 1000] [--seed 0] [--threads 2] [--quick]

All in one run, on the same data and the same torch thread count (--threads, default 2: the
project's machine has 2 cores):

1. --replicates participant-bootstrap replicates of planar3_sim (naturalness, contraction;
   family full, normalization frobenius): replicate b counts participant p w_bp times (w drawn as
   `metriclearn-evaluate evaluation=bootstrap` draws them, `resample_participants`), so its answer counts are sum_p w_bp * participant_counts[p]. They are
   fitted by one `fit_batched` call and by a loop of `scipy.optimize.minimize(method="L-BFGS-B",
   jac=True)`, one fit per replicate, minimising the same objective (the summed KL minus the
   family's log prior, value and gradient by torch autograd, float64) in the same parameters
   (the family's raw parameters, from 0), with tolerances tight enough to reach the optimum
   (gtol 1e-9, ftol 1e-15). The loop runs in 4 rounds with the batched fit timed between them
   (the machine's speed drifts). Printed: the seconds of each, iterations, and how closely they
   agree at the optima (KL, relative, and M); where they disagree, which one is lower and why.
2. How one fit's time grows with the number of questions (1e2 to 1e5, simulated: starts
   uniform within the joint limits, choices the start plus N(0, 1) rad per joint, 20 answers
   per question from the paper's naturalness/contraction population metric) and with the
   dof (planar3 full, jaco7 diagonal and full): seconds for B = 1 and for B = 100 problems on
   100 questions (independent answers to the same questions), iterations and the converged
   share; and single fits of 10 of the 100 problems, for the per-problem gain of batching.
3. The ratios, measured in this run; the last line is the bootstrap's
   `batched vs scipy loop: <scipy loop seconds / fit_batched seconds>x`.

Takes about 3 minutes on an idle 2-core machine (the SciPy loop is about half of it); --quick,
a smoke test (8 replicates, 100 questions, B = 2), about 10 s with torch's import. Timings are only
meaningful on a quiet machine: with 2 torch threads and another process busy on one of the two
cores, these small operations run several times slower (torch's threads wait for each other at
every operation, `metriclearn.projection.threads`), so on a shared machine compare with --threads 1 as well.
SciPy's OpenBLAS runs on one thread (OPENBLAS_NUM_THREADS=1 unless set otherwise): its spinning
workers beside 2 torch threads made the SciPy loop 7x slower.
"""

from __future__ import annotations

import os

if __name__ == "__main__":
    # SciPy's L-BFGS-B calls the OpenBLAS bundled with NumPy/SciPy, whose worker threads spin after
    # each call; beside 2 torch threads they oversubscribe 2 cores (0.69 s per SciPy fit instead of
    # 0.097 s, measured). OpenBLAS reads this when it loads, so it is set before NumPy is imported.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402 (after the environment OpenBLAS reads)
import collections  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402
from scipy.optimize import minimize  # noqa: E402
from tqdm import tqdm  # noqa: E402

from metriclearn import robots  # noqa: E402
from metriclearn.data import PreferenceDataset, load_dataset  # noqa: E402
from metriclearn.evaluation.bootstrap import resample_participants  # noqa: E402
from metriclearn.learning.batched_fit import fit_batched  # noqa: E402
from metriclearn.learning.fit_checks import stationarity_residual  # noqa: E402
from metriclearn.model.choice_model import choice_probabilities  # noqa: E402
from metriclearn.model.metrics import build_metric  # noqa: E402
from metriclearn.model.objective import per_question_kl  # noqa: E402
from metriclearn.simulation import ground_truth
from metriclearn.simulation.simulate import metric_from  # noqa: E402

DATASET = Path(__file__).resolve().parents[1] / "datasets" / "planar3_sim"  # the repository's, wherever the run starts
CRITERION, TASK, FAMILY, NORMALIZATION = "naturalness", "contraction", "full", "frobenius"
SCIPY_OPTIONS = {"gtol": 1e-9, "ftol": 1e-15, "maxiter": 100_000, "maxfun": 100_000}
AGREEMENT = (1e-6, 1e-5)  # the thresholds counted for the KL (relative) and M (absolute) differences
SATURATED = 10.0  # a raw parameter beyond this sits on a tanh plateau (tanh'(10) ~ 8e-9): the loss is flat in it
SCALING_CASES = (("planar3", "full"), ("jaco7", "diagonal"), ("jaco7", "full"))
ANSWERS_PER_QUESTION = 20
CHOICES = 4
ROUNDS = 4  # chunks of the SciPy loop (1 with --quick), the batched fit timed between them
DRIFT = 1.5  # rounds whose ratios differ by more than this say the load changed within the run
SINGLES = 10  # single fits timed against the B problems at once (of the same problems)


def bootstrap_problems(replicates: int, seed: int) -> tuple[dict[str, torch.Tensor], torch.Tensor, list[bool], int]:
    """The dataset's questions, the replicates' answer frequencies (B, n, m), the robot's continuous joints and P."""
    dataset = PreferenceDataset(load_dataset(DATASET), CRITERION, TASK)
    per_participant = dataset.participant_counts
    people = per_participant.shape[0]
    weights = resample_participants(people, range(replicates), seed)  # (B, P): metriclearn-evaluate's own resampling
    counts = torch.einsum("bp,pnm->bnm", weights, per_participant)
    if not bool((counts.sum(-1) > 0).all()):  # every participant of planar3_sim answers every question
        raise SystemExit(f"a replicate has a question without answers in {DATASET}; frequencies undefined")
    continuous = robots.load(dataset.robot_name).continuous.tolist()
    return dataset.batch(), counts / counts.sum(-1, keepdim=True), continuous, people


class ScipyObjective:
    """The objective of one problem as SciPy's fun(x) -> (value, gradient), x the family's raw parameters."""

    def __init__(self, continuous: list[bool]):
        self.metric = build_metric(FAMILY, len(continuous), continuous, NORMALIZATION)
        self.parameters = list(self.metric.parameters())
        self.size = sum(p.numel() for p in self.parameters)

    def set(self, x: np.ndarray) -> None:
        with torch.no_grad():
            torch.nn.utils.vector_to_parameters(torch.from_numpy(x), self.parameters)

    def __call__(self, x: np.ndarray, batch: dict[str, torch.Tensor]) -> tuple[float, np.ndarray]:
        self.set(x)
        loss = per_question_kl(self.metric, batch).sum() - self.metric.log_prior()
        gradient = torch.autograd.grad(loss, self.parameters)
        return loss.item(), torch.cat(gradient).numpy()


def scipy_fits(objective: ScipyObjective, batches: list[dict[str, torch.Tensor]], progress: tqdm) -> list:
    """One L-BFGS-B fit per replicate, from 0."""
    results = []
    for batch in batches:
        results.append(
            minimize(
                objective, np.zeros(objective.size), args=(batch,), jac=True, method="L-BFGS-B", options=SCIPY_OPTIONS
            )
        )
        progress.update()
    return results


def optima(
    objective: ScipyObjective, results: list, batches: list[dict[str, torch.Tensor]]
) -> tuple[torch.Tensor, torch.Tensor]:
    """The KL (B,) and M (B, d, d) where the SciPy fits stopped."""
    kl, matrices = [], []
    with torch.no_grad():
        for result, batch in zip(results, batches):
            objective.set(result.x)
            kl.append(per_question_kl(objective.metric, batch).sum())
            matrices.append(objective.metric.matrix())
    return torch.stack(kl), torch.stack(matrices)


def report_agreement(fit, results, kl, matrices, batches, continuous) -> None:
    """How closely the two reach the same optima, and on the replicates where they do not, which is lower and why."""
    relative = (fit.kl - kl).abs() / kl
    difference = (fit.matrices - matrices).abs().amax((-2, -1))
    low, high = AGREEMENT
    print("\nagreement at the optima (fit_batched vs scipy), over the replicates:")
    print(
        f"  KL, relative difference: max {relative.max().item():.2e}; over {low:g}: {int((relative > low).sum())}, "
        f"over {high:g}: {int((relative > high).sum())}"
    )
    print(
        f"  M, max |difference|:     max {difference.max().item():.2e}; over {low:g}: {int((difference > low).sum())}, "
        f"over {high:g}: {int((difference > high).sum())}"
    )
    saturated = [
        int((x.abs().amax(-1) > SATURATED).sum())
        for x in (fit.parameters, torch.from_numpy(np.stack([r.x for r in results])))
    ]
    print(
        f"  optima with a raw parameter beyond {SATURATED:g} (on a tanh plateau: M barely moves with it, so M is "
        f"determined there only up to that flat direction): {saturated[0]} (fit_batched), {saturated[1]} (scipy)"
    )
    messages = collections.Counter(result.message for result in results)
    print("  scipy stopped by: " + "; ".join(f"{message!r} {count}" for message, count in messages.most_common()))
    apart = ((relative > low) | (difference > high)).nonzero().flatten().tolist()
    if not apart:
        print(f"  both reach the same optimum on every replicate (KL within {low:g}, M within {high:g})")
        return
    print(
        f"  replicates apart (KL over {low:g} relative or M over {high:g}): {len(apart)}; at each, the stationarity "
        "residual in M (fit_checks; 0 at an optimum) and the largest |raw parameter|:"
    )
    for b in apart:
        residuals = [
            stationarity_residual(m, batches[b], continuous, FAMILY, NORMALIZATION)
            for m in (fit.matrices[b], matrices[b])
        ]
        lower = "fit_batched" if fit.kl[b] < kl[b] else "scipy"
        print(
            f"    #{b}: KL {fit.kl[b].item():.10g} (batched) vs {kl[b].item():.10g} (scipy), lower: {lower}; |dM| {difference[b].item():.1e}; "
            f"residual {residuals[0]:.1e} vs {residuals[1]:.1e}; |theta| {fit.parameters[b].abs().max().item():.1f} vs "
            f"{np.abs(results[b].x).max():.1f}; scipy: {results[b].message}"
        )
    higher = [b for b in apart if bool(fit.kl[b] < kl[b])]
    stalled = [b for b in higher if np.abs(results[b].x).max() > SATURATED]
    print(f"  scipy ends higher on {len(higher)} of them, fit_batched on {len(apart) - len(higher)}", end="")
    print(
        f"; on {len(stalled)} of scipy's, with a raw parameter beyond {SATURATED:g} (a tanh plateau, where the loss "
        "is flat in it): scipy stopped early there"
        if stalled
        else ""
    )


def timed_batched(questions: dict[str, torch.Tensor], probs: torch.Tensor, continuous: list[bool]):
    """Wall and CPU seconds of one `fit_batched` call on every replicate, and the fit."""
    wall, cpu = time.perf_counter(), time.process_time()
    fit = fit_batched(FAMILY, len(continuous), questions["start"], questions["choices"], probs, continuous=continuous)
    return time.perf_counter() - wall, time.process_time() - cpu, fit


def bootstrap(replicates: int, seed: int, rounds: int) -> float:
    """Part 1: the batched fit and the SciPy loop on the same replicates; returns the ratio of their wall seconds.

    The machine's speed drifts within a run (README, Benchmarks), so the SciPy loop runs in
    `rounds` chunks with the whole batched fit timed before each and after the last: the ratio
    is the loop's seconds over the median of those timings, and each round's own ratio is printed.
    """
    questions, probs, continuous, people = bootstrap_problems(replicates, seed)
    n, m = probs.shape[1:]
    print(
        f"\n{replicates} participant-bootstrap replicates of {DATASET.name} ({CRITERION}, {TASK}: {n} questions x {m} choices, "
        f"{people} participants), family {FAMILY}, normalization {NORMALIZATION}, seed {seed}"
    )
    timed_batched(questions, probs[:2], continuous)  # first-call costs (vmap, lazy imports) are not the fit's
    objective = ScipyObjective(continuous)
    batches = [{"start": questions["start"], "choices": questions["choices"], "probs": p} for p in probs]
    chunks = np.array_split(np.arange(replicates), rounds)
    batched, loop, results = [timed_batched(questions, probs, continuous)], [], []
    with tqdm(total=replicates, desc="scipy L-BFGS-B fits") as progress:
        for chunk in chunks:
            wall, cpu = time.perf_counter(), time.process_time()
            results += scipy_fits(objective, [batches[b] for b in chunk], progress)
            loop.append((time.perf_counter() - wall, time.process_time() - cpu))
            batched.append(timed_batched(questions, probs, continuous))
    fit = batched[-1][2]
    seconds, cpu = (sum(x[k] for x in loop) for k in (0, 1))
    batched_wall, batched_cpu = (float(np.median([x[k] for x in batched])) for k in (0, 1))
    print(
        "  round   fit_batched s (all replicates)   scipy s (its chunk)   fits   ratio (scipy per replicate / batched)"
    )
    ratios = []
    for k, (chunk, (chunk_seconds, _)) in enumerate(zip(chunks, loop)):
        ratios.append(chunk_seconds * replicates / len(chunk) / ((batched[k][0] + batched[k + 1][0]) / 2))
        print(
            f"  {k + 1:5d}   {batched[k][0]:8.2f} before, {batched[k + 1][0]:8.2f} after   {chunk_seconds:10.2f}   {len(chunk):5d}   "
            f"{ratios[-1]:6.1f}x"
        )
    if max(ratios) > DRIFT * min(ratios):
        print(
            f"  the rounds' ratios differ by more than {DRIFT:g}x: the machine's load changed during the run, rerun it on a quiet one"
        )
    iterations = np.array([result.nit for result in results])
    evaluations = np.array([result.nfev for result in results])
    print("  method                    wall s   CPU s   per fit   iterations mean / max   converged")
    print(
        f"  fit_batched, one call   {batched_wall:8.2f} {batched_cpu:7.2f}  {1e3 * batched_wall / replicates:6.2f} ms   "
        f"{fit.iterations.double().mean().item():6.1f} / {fit.iterations.max().item():3d}          "
        f"{int(fit.converged.sum())}/{replicates} (median of {len(batched)} timings)"
    )
    print(
        f"  scipy L-BFGS-B loop     {seconds:8.2f} {cpu:7.2f}  {1e3 * seconds / replicates:6.2f} ms   "
        f"{iterations.mean():6.1f} / {iterations.max():3d}          {sum(r.success for r in results)}/{replicates} "
        f"(its own tests; {evaluations.mean():.1f} evaluations per fit)"
    )
    print(
        f"  CPU seconds, scipy loop / fit_batched: {cpu / batched_cpu:.1f}x (with one thread, less sensitive to other "
        "processes than wall time)"
    )
    kl, matrices = optima(objective, results, batches)
    report_agreement(fit, results, kl, matrices, batches, continuous)
    return seconds / batched_wall


def simulated_problems(robot_name: str, questions: int, problems: int, seed: int):
    """Random questions for the robot and `problems` answer sets from the planted metric: start, choices, probs (B, n, m)."""
    robot = robots.load(robot_name)
    planted = metric_from(*ground_truth.populations(robot_name)[CRITERION][TASK])
    g = torch.Generator().manual_seed(seed)
    start = robot.sample(questions, g)
    choices = start[:, None] + torch.randn(questions, CHOICES, robot.dof, generator=g, dtype=torch.float64)
    truth = choice_probabilities(planted, start, choices, robot.continuous)
    answers = torch.multinomial(truth.repeat(problems, 1), ANSWERS_PER_QUESTION, replacement=True, generator=g)
    counts = F.one_hot(answers, CHOICES).sum(1).to(torch.float64).reshape(problems, questions, CHOICES)
    return robot, start, choices, counts / ANSWERS_PER_QUESTION


def timed_fit(
    robot, family: str, start: torch.Tensor, choices: torch.Tensor, probs: torch.Tensor
) -> tuple[float, object]:
    begin = time.perf_counter()
    fit = fit_batched(family, robot.dof, start, choices, probs, continuous=robot.continuous.tolist())
    return time.perf_counter() - begin, fit


def scaling(sizes: list[int], problems: int, seed: int) -> dict[tuple[str, str], tuple[float, float]]:
    """Part 2: seconds by questions and dof; returns per case the seconds per problem of B problems at once
    and of single fits (B = 1) of the first `SINGLES` of the same problems."""
    print(
        f"\nfit_batched by questions and dof (simulated: {ANSWERS_PER_QUESTION} answers per question from the "
        f"{CRITERION}/{TASK} population metric, {CHOICES} choices)"
    )
    print("  robot    family     d   P   questions     B    seconds   iterations mean / max   converged")
    per_problem = {}
    for robot_name, family in SCALING_CASES:
        runs = [(questions, 1) for questions in sizes] + [(sizes[0], problems)]
        for questions, count in runs:
            robot, start, choices, probs = simulated_problems(robot_name, questions, count, seed)
            seconds, fit = timed_fit(robot, family, start, choices, probs)
            d, p = fit.matrices.shape[-1], fit.parameters.shape[-1]
            print(
                f"  {robot_name:8s} {family:9s} {d:2d}  {p:2d}  {questions:10,d}  {count:4d}  {seconds:9.3f}   "
                f"{fit.iterations.double().mean().item():6.1f} / {fit.iterations.max().item():3d}          "
                f"{fit.converged.double().mean().item():6.1%}"
            )
        singles = [timed_fit(robot, family, start, choices, probs[b : b + 1])[0] for b in range(min(SINGLES, problems))]
        per_problem[(robot_name, family)] = (seconds / problems, float(np.mean(singles)))
    return per_problem


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--replicates", type=int, default=None, help="bootstrap replicates (default 1000; 8 with --quick)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the replicates and the simulated questions")
    parser.add_argument(
        "--threads", type=int, default=2, help="torch threads for every fit (default 2, the machine's cores)"
    )
    parser.add_argument("--quick", action="store_true", help="a smoke test: 8 replicates, 100 questions, B = 2")
    args = parser.parse_args()
    if args.replicates is None:
        args.replicates = 8 if args.quick else 1000
    sizes, problems = ([100], 2) if args.quick else ([100, 1_000, 10_000, 100_000], 100)
    torch.set_num_threads(args.threads)
    print(
        f"torch {torch.__version__}, {os.cpu_count()} CPUs, {torch.get_num_threads()} torch threads, OPENBLAS_NUM_THREADS="
        f"{os.environ.get('OPENBLAS_NUM_THREADS')}; load average {os.getloadavg()[0]:.2f} at start (timings need a quiet machine)"
    )
    ratio = bootstrap(args.replicates, args.seed, 1 if args.quick else ROUNDS)
    per_problem = scaling(sizes, problems, args.seed)
    print("\nratios measured in this run:")
    for (robot_name, family), (together, alone) in per_problem.items():
        print(
            f"  {robot_name} {family}, {sizes[0]} questions: B = {problems} at once {1e3 * together:.1f} ms per problem, "
            f"single fits of {min(SINGLES, problems)} of them {1e3 * alone:.1f} ms each: {alone / together:.1f}x"
        )
    print(f"batched vs scipy loop: {ratio:.1f}x")


if __name__ == "__main__":
    main()
