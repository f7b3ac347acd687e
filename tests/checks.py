"""Shared numerical checkers for the test-suite (float64, seeded)."""

from __future__ import annotations

import logging
import math
import sys
from collections.abc import Callable
from pathlib import Path

import torch

__all__ = [
    "assert_close",
    "autograd_jacobian",
    "compose_config",
    "finite_difference_jacobian",
    "gen",
    "hydra_in_process",
    "job_folder",
    "random_metrics",
    "proxy_points",
]


def gen(seed: int = 0) -> torch.Generator:
    """A CPU generator seeded with `seed`: every random draw of the tests is reproducible."""
    return torch.Generator().manual_seed(seed)


def assert_close(actual: torch.Tensor, expected: torch.Tensor, atol: float = 1e-10, rtol: float = 0.0) -> None:
    """`torch.testing.assert_close` with float64 defaults that do not hide errors."""
    torch.testing.assert_close(actual, expected, atol=atol, rtol=rtol)


def autograd_jacobian(f: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor) -> torch.Tensor:
    """Jacobian of f at an unbatched x by reverse-mode autograd: (*f.shape, *x.shape)."""
    return torch.autograd.functional.jacobian(f, x)


def finite_difference_jacobian(
    f: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor, eps: float = 1e-6
) -> torch.Tensor:
    """Central-difference Jacobian of f at an unbatched 1-D x: (*f.shape, n)."""
    columns = []
    for i in range(x.shape[-1]):
        step = torch.zeros_like(x)
        step[i] = eps
        columns.append((f(x + step) - f(x - step)) / (2 * eps))
    return torch.stack(columns, dim=-1)


def random_metrics(n: int, d: int, seed: int, condition: float = 30.0) -> torch.Tensor:
    """(n, d, d) random SPD metrics: eigenvalues log-uniform in [1, condition], random axes."""
    g = gen(seed)
    axes, _ = torch.linalg.qr(torch.randn(n, d, d, generator=g, dtype=torch.float64))
    eig = torch.exp(torch.rand(n, d, generator=g, dtype=torch.float64) * math.log(condition))
    m = axes @ torch.diag_embed(eig) @ axes.mT
    return (m + m.mT) / 2


def job_folder(sweep: Path, number: int) -> Path:
    """A sweep's job folder by its number (named by the number, then the job's overrides: ``1-criterion=closeness``)."""
    [folder] = [path for path in sweep.iterdir() if path.name == str(number) or path.name.startswith(f"{number}-")]
    return folder


def compose_config(name: str, *overrides: str, return_hydra_config: bool = False):
    """The command lines' config `name` ("config": metriclearn-train, "evaluate": metriclearn-evaluate) composed
    in-process with `overrides`, as the command line composes it: what `metriclearn.cli.train.run` and
    `metriclearn.cli.evaluate.run` take, without an interpreter start-up per case."""
    from hydra import compose, initialize_config_module

    from metriclearn.cli.train import CONFIG_PACKAGE

    with initialize_config_module(config_module=CONFIG_PACKAGE, version_base="1.3"):
        return compose(name, overrides=list(overrides), return_hydra_config=return_hydra_config)


def proxy_points(robot, q: torch.Tensor) -> torch.Tensor:
    """The collision proxy's points (`Robot.proxy`) from the pytorch-kinematics chain's frames,
    each offset carried by its frame's transform: (..., P, workspace_dim)."""
    proxy, k = robot.proxy, robot.workspace_dim
    transforms = robot.frame_transforms(q)[..., proxy.frame_tensor, :, :]
    offsets = torch.nn.functional.pad(proxy.offset_tensor, (0, 3 - k))
    return ((transforms[..., :3, :3] @ offsets.unsqueeze(-1)).squeeze(-1) + transforms[..., :3, 3])[..., :k]


def hydra_in_process(main: Callable[[], None], *arguments: str) -> None:
    """A console script's `main` (`metriclearn.cli.train.main`, `metriclearn.cli.evaluate.main`) with `arguments` as
    its command line, in this process: Hydra's parsing, callbacks, output folders and (with ``-m``) its basic
    launcher as on the command line, without an interpreter and its imports per run. A failing run raises
    SystemExit. The root logger's handlers that Hydra's job logging adds are closed and removed after."""
    root = logging.getLogger()
    handlers, level, argv = list(root.handlers), root.level, sys.argv
    sys.argv = ["metriclearn", *arguments]
    try:
        main()
    finally:
        sys.argv = argv
        for handler in root.handlers:
            if handler not in handlers:
                handler.close()
        root.handlers = handlers
        root.setLevel(level)
