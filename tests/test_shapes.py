"""broadcast_shapes against torch.broadcast_shapes, the reference."""

from __future__ import annotations

import pytest
import torch

from metriclearn.geometry.shapes import broadcast_shapes


@pytest.mark.parametrize(
    "shapes", [(), ((),), ((3,), ()), ((4, 1), (3,)), ((2, 1, 5), (1, 3, 1), (5,)), ((0,), (1,)), ((2, 0), (0,))]
)
def test_broadcast_shapes_matches_torch(shapes):
    assert broadcast_shapes(*shapes) == torch.broadcast_shapes(*shapes)


@pytest.mark.parametrize("shapes", [((2,), (3,)), ((4, 2), (1, 3)), ((0,), (2,))])
def test_shapes_that_clash_raise_as_torch_does(shapes):
    with pytest.raises(RuntimeError):
        torch.broadcast_shapes(*shapes)
    with pytest.raises(RuntimeError, match="do not broadcast"):
        broadcast_shapes(*shapes)
