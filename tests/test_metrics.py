"""Metric modules: SPD parameterisations, distances with wrapping, costs/correlations, LKJ prior, gradients."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import torch

import metriclearn.model.metrics as metrics
from metriclearn.errors import MetricLearnError
from metriclearn.model.metrics import (
    METRICS,
    Conditional,
    Diagonal,
    Euclidean,
    Full,
    MetricOptionError,
    build_metric,
    family_options,
)
from metriclearn.model.metrics.metric import MAX_COST_RATIO
from metriclearn.model.objective import per_question_kl

from checks import assert_close, autograd_jacobian, finite_difference_jacobian

FAMILIES = sorted(name for name, family in METRICS.items() if not family.conditional)  # one M each
NORMALIZATIONS = ["frobenius", "free"]


def _parameter_vector(metric: torch.nn.Module) -> torch.Tensor:
    return torch.cat([p.detach().reshape(-1) for p in metric.parameters()] + [torch.zeros(0, dtype=torch.float64)])


def _set_parameters(metric: torch.nn.Module, vector: torch.Tensor) -> None:
    offset = 0
    for p in metric.parameters():
        p.data = vector[offset : offset + p.numel()].reshape(p.shape)
        offset += p.numel()


def _as_function(metric: torch.nn.Module, output):
    """theta (k,) -> output(metric with its parameters cut from theta), differentiable in theta."""
    saved = dict(metric.named_parameters())

    def f(theta: torch.Tensor) -> torch.Tensor:
        offset = 0
        for name, p in saved.items():
            metric._parameters[name] = theta[offset : offset + p.numel()].reshape(p.shape)
            offset += p.numel()
        try:
            return output(metric)
        finally:
            metric._parameters.update(saved)

    return f


def _random_batch(dof: int, n: int = 5, m: int = 4, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    start = (torch.rand(n, dof, generator=g, dtype=torch.float64) * 2 - 1) * math.pi
    choices = start[:, None, :] + 2.0 * torch.randn(n, m, dof, generator=g, dtype=torch.float64)
    probs = torch.rand(n, m, generator=g, dtype=torch.float64)
    probs[0, 1] = 0.0  # an unchosen answer
    return {"start": start, "choices": choices, "probs": probs / probs.sum(-1, keepdim=True)}


def test_registry_and_public_names():
    assert METRICS == {"euclidean": Euclidean, "diagonal": Diagonal, "full": Full, "conditional": Conditional}
    assert (metrics.Euclidean, metrics.Diagonal, metrics.Full) == (Euclidean, Diagonal, Full)
    with pytest.raises(
        MetricLearnError, match=r"unknown metric family 'cholesky'.*\['conditional', 'diagonal', 'euclidean', 'full'\]"
    ):
        build_metric("cholesky", 3)
    with pytest.raises(
        MetricLearnError, match=r"^lkj_eta=2\.0: metric family 'diagonal' has no option 'lkj_eta'; expected none$"
    ):
        build_metric("diagonal", 3, lkj_eta=2.0)
    with pytest.raises(MetricLearnError, match=r"^joint=\[0\]: .* has no option 'joint'; expected one of basis, "):
        build_metric("conditional", 3, joint=[0])
    with pytest.raises(MetricLearnError, match=r"^normalization='unit'; expected one of \['frobenius', 'free'\]"):
        Full(3, normalization="unit")
    with pytest.raises(MetricLearnError, match="continuous must be 3 booleans"):
        Diagonal(3, continuous=[True, False])
    with pytest.raises(MetricLearnError, match="lkj_eta must be a positive number"):
        Full(3, lkj_eta=0.0)


#: a refused value of every family's every option (a wrong type, then one out of range), with the basis that reads it
BAD_OPTIONS = {
    ("full", "lkj_eta"): ("strong", 0.0),
    ("conditional", "basis"): (["fourier"], "wavelet"),
    ("conditional", "frequencies"): (1.5, -1),
    ("conditional", "joints"): (3, [0, 0]),
    ("conditional", "hidden"): ("8", 0),
    ("conditional", "strength"): ("auto", -1.0),
    ("conditional", "lkj_eta"): (True, -2.0),
    ("conditional", "seed"): ("abc", -1),
}


def test_every_refused_option_starts_with_its_name():
    """Each option of each family, and the normalization, is refused by a MetricOptionError that carries its name
    (what `metriclearn.cli.metric_keys` names the key by) and reads it first, however it is keyed."""
    assert set(BAD_OPTIONS) == {(family, name) for family in METRICS for name in family_options(family)}
    refused = [(family, name, value) for (family, name), values in BAD_OPTIONS.items() for value in values]
    refused += [(family, "lkj_eta", 2.0) for family in ("euclidean", "diagonal")]  # an option the family lacks
    refused += [(family, "normalization", "unit") for family in METRICS]
    for family, name, value in refused:
        with pytest.raises(MetricOptionError, match=rf"^{name}(=| must )") as refusal:
            build_metric(family, 3, **{name: value})
        assert refusal.value.option == name and repr(value) in str(refusal.value)
        keyed = refusal.value.keyed(f"metric.options.{name}")
        assert isinstance(keyed, MetricOptionError) and keyed.option == name
        assert str(keyed) == f"metric.options.{str(refusal.value)}"
        assert str(pickle.loads(pickle.dumps(keyed))) == str(keyed)


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("normalization", NORMALIZATIONS)
def test_initial_metric_is_euclidean_with_unit_norm(family, normalization):
    metric = build_metric(family, 4, normalization=normalization)
    assert_close(metric.matrix().detach(), torch.eye(4, dtype=torch.float64) / 2, atol=1e-15)
    assert ("log_scale" in dict(metric.named_parameters())) == (normalization == "free")


@pytest.mark.parametrize("family", ["diagonal", "full"])
@pytest.mark.parametrize("normalization", NORMALIZATIONS)
def test_from_matrix_reproduces_the_matrix(family, normalization):
    g = torch.Generator().manual_seed(1)
    a = torch.randn(5, 5, generator=g, dtype=torch.float64)
    target = a @ a.T + 0.5 * torch.eye(5, dtype=torch.float64)
    if family == "diagonal":
        target = torch.diag(target.diagonal())
    if normalization == "frobenius":
        target = target / torch.linalg.matrix_norm(target)
    metric = METRICS[family].from_matrix(target, normalization=normalization)
    assert_close(metric.matrix().detach(), target, atol=1e-12)


def test_from_matrix_rejects_what_the_family_cannot_represent():
    full = torch.tensor([[1.0, 0.5], [0.5, 1.0]], dtype=torch.float64)
    with pytest.raises(MetricLearnError, match="expects a diagonal matrix"):
        Diagonal.from_matrix(full, normalization="free")
    with pytest.raises(MetricLearnError, match="multiple of the identity"):
        Euclidean.from_matrix(torch.diag(torch.tensor([1.0, 2.0], dtype=torch.float64)), normalization="free")
    with pytest.raises(MetricLearnError, match="needs \\|\\|M\\|\\|_F = 1"):
        Full.from_matrix(full)
    with pytest.raises(MetricLearnError, match="positive-definite"):
        Full.from_matrix(torch.tensor([[1.0, 2.0], [2.0, 1.0]], dtype=torch.float64), normalization="free")
    with pytest.raises(MetricLearnError, match="differ by more than the representable ratio"):
        Diagonal.from_matrix(
            torch.diag(torch.tensor([1.0, 10 * MAX_COST_RATIO], dtype=torch.float64)), normalization="free"
        )


@pytest.mark.parametrize("family", FAMILIES)
def test_sq_dist_wraps_only_continuous_joints(family):
    continuous = [True, False, True]
    metric = METRICS[family].from_matrix(
        {
            "euclidean": torch.eye(3),
            "diagonal": torch.diag(torch.tensor([1.0, 2.0, 0.5])),
            "full": torch.tensor([[1.0, 0.3, -0.2], [0.3, 2.0, 0.4], [-0.2, 0.4, 0.5]]),
        }[family].double(),
        continuous=continuous,
        normalization="free",
    )
    g = torch.Generator().manual_seed(2)
    a = (torch.rand(6, 3, generator=g, dtype=torch.float64) * 2 - 1) * 3 * math.pi
    b = (torch.rand(6, 3, generator=g, dtype=torch.float64) * 2 - 1) * 3 * math.pi
    diff = (a - b).numpy()
    diff[:, [0, 2]] = np.angle(np.exp(1j * diff[:, [0, 2]]))  # independent wrap to (-pi, pi]
    m = metric.matrix().detach().numpy()
    expected = np.einsum("ni,ij,nj->n", diff, m, diff)
    np.testing.assert_allclose(metric.sq_dist(a, b).detach().numpy(), expected, rtol=1e-13)
    # broadcasting: (n, 1, d) against (1, k, d)
    assert metric.sq_dist(a[:, None, :], b[None, :4, :]).shape == (6, 4)
    # the wrap point: a difference of exactly -pi is +pi, 2*pi + 0.1 is 0.1
    edge = metric.sq_dist(
        torch.tensor([math.pi, 0.0, 2 * math.pi + 0.1], dtype=torch.float64),
        torch.tensor([2 * math.pi, 0.0, 0.0], dtype=torch.float64),
    )
    d = np.array([math.pi, 0.0, 0.1])
    np.testing.assert_allclose(edge.item(), d @ m @ d, rtol=1e-12)
    with pytest.raises(MetricLearnError, match="3 joints in the last dimension"):
        metric.sq_dist(torch.zeros(2), torch.zeros(2))


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("normalization", NORMALIZATIONS)
def test_costs_and_correlations(family, normalization):
    metric = build_metric(family, 3, normalization=normalization)
    with torch.no_grad():
        _set_parameters(
            metric,
            0.8
            * torch.randn(
                _parameter_vector(metric).numel(), generator=torch.Generator().manual_seed(3), dtype=torch.float64
            ),
        )
    m = metric.matrix().detach().numpy()
    np.testing.assert_array_equal(metric.costs().detach().numpy(), np.diag(m))
    r = metric.correlations().detach().numpy()
    np.testing.assert_array_equal(np.diag(r), np.ones(3))
    np.testing.assert_allclose(r, m / np.sqrt(np.outer(np.diag(m), np.diag(m))), rtol=1e-14)
    if normalization == "frobenius":
        assert abs(np.linalg.norm(m) - 1.0) < 1e-14
    if family == "full":
        np.testing.assert_allclose(r, metric.correlation_matrix().detach().numpy(), atol=1e-14)


# The Frobenius-normalised Euclidean metric has no parameters to push to extremes.
PARAMETERISED = [(f, n) for f in FAMILIES for n in NORMALIZATIONS if (f, n) != ("euclidean", "frobenius")]


@pytest.mark.parametrize(("family", "normalization"), PARAMETERISED)
@pytest.mark.parametrize("scale", [50.0, 1e3, 1e8, 1e300])
@pytest.mark.parametrize("dof", [3, 7])
def test_extreme_parameters_stay_spd_and_finite(family, normalization, scale, dof):
    metric = build_metric(
        family,
        dof,
        continuous=[True] + [False] * (dof - 1),
        normalization=normalization,
        **({"lkj_eta": 2.0} if family == "full" else {}),
    )
    k = _parameter_vector(metric).numel()
    assert k > 0
    g = torch.Generator().manual_seed(int(math.log10(scale)) + dof)
    for signs in (
        torch.randn(k, generator=g, dtype=torch.float64).sign(),
        torch.ones(k, dtype=torch.float64),
        -torch.ones(k, dtype=torch.float64),
    ):
        _set_parameters(metric, scale * signs)
        m = metric.matrix()
        assert torch.isfinite(m).all()
        assert torch.equal(m, m.T)
        assert torch.linalg.cholesky_ex(m.detach()).info.item() == 0
        assert torch.linalg.eigvalsh(m.detach()).min() > 0
        loss = per_question_kl(metric, _random_batch(dof)).sum() - metric.log_prior()
        grads = torch.autograd.grad(loss, list(metric.parameters()))
        assert torch.isfinite(loss) and all(torch.isfinite(gr).all() for gr in grads)
        assert torch.isfinite(metric.correlations()).all() and torch.isfinite(metric.costs()).all()


@pytest.mark.parametrize("family", ["diagonal", "full"])
@pytest.mark.parametrize("normalization", NORMALIZATIONS)
def test_gradients_match_finite_differences(family, normalization):
    metric = build_metric(
        family,
        4,
        continuous=[True, False, False, True],
        normalization=normalization,
        **({"lkj_eta": 1.5} if family == "full" else {}),
    )
    theta = 0.7 * torch.randn(
        _parameter_vector(metric).numel(), generator=torch.Generator().manual_seed(4), dtype=torch.float64
    )
    batch = _random_batch(4)
    outputs = {
        "matrix": lambda mt: mt.matrix().reshape(-1),
        "loss": lambda mt: (per_question_kl(mt, batch).sum() - mt.log_prior()).reshape(1),
    }
    for output in outputs.values():
        f = _as_function(metric, output)
        assert_close(autograd_jacobian(f, theta), finite_difference_jacobian(f, theta, eps=1e-6), atol=1e-7, rtol=1e-6)


def test_lkj_prior_follows_the_lkj_density():
    """LKJ(eta): log p(R) = (eta - 1) log det R + terms independent of eta, so differences of
    differences between two R and two eta are (eta1 - eta2) (log det R_a - log det R_b)."""
    a = Full.from_matrix(
        torch.tensor([[1.0, 0.6, 0.2], [0.6, 1.0, -0.3], [0.2, -0.3, 1.0]], dtype=torch.float64),
        normalization="free",
        lkj_eta=1.0,
    )
    b = Full.from_matrix(
        torch.tensor([[1.0, -0.1, 0.5], [-0.1, 1.0, 0.1], [0.5, 0.1, 1.0]], dtype=torch.float64),
        normalization="free",
        lkj_eta=1.0,
    )

    def prior(metric, eta):
        metric.lkj_eta = eta
        return metric.log_prior().item()

    logdet = [torch.linalg.slogdet(mt.correlations().detach())[1].item() for mt in (a, b)]
    lhs = (prior(a, 4.0) - prior(b, 4.0)) - (prior(a, 1.5) - prior(b, 1.5))
    assert lhs == pytest.approx((4.0 - 1.5) * (logdet[0] - logdet[1]), rel=1e-10)
    assert Full(3).log_prior().item() == 0.0 and Diagonal(3).log_prior().item() == 0.0
