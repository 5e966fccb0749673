"""Eq. 9, `skills.compose`: values, stability, weight rules, numpy and torch alike."""

import numpy as np
import pytest
import torch

from skills import check_weights, compose

RNG = np.random.default_rng(0)
QS = RNG.normal(size=(3, 4, 5))
W = np.array([0.2, 0.5, 0.3])


def test_matches_eq9_written_out():
    tau = 0.7
    expected = tau * np.log(sum(w * np.exp(q / tau) for w, q in zip(W, QS, strict=True)))
    np.testing.assert_allclose(compose(QS, W, tau), expected, rtol=1e-13)


def test_numpy_and_torch_give_the_same_numbers():
    for tau in (0.05, 1.0, 3.0):
        from_numpy = compose(QS, W, tau)
        from_torch = compose(torch.from_numpy(QS), W, tau)
        assert isinstance(from_torch, torch.Tensor) and from_torch.dtype == torch.float64
        np.testing.assert_allclose(from_torch.numpy(), from_numpy, rtol=1e-13)


def test_the_result_keeps_the_dtype_and_takes_torch_weights():
    as_float32 = compose(QS.astype(np.float32), W, 0.5)
    assert as_float32.dtype == np.float32 and as_float32.shape == (4, 5)
    tensor = compose(torch.from_numpy(QS).float(), torch.tensor(W), 0.5)
    assert tensor.dtype == torch.float32
    np.testing.assert_allclose(tensor.numpy(), as_float32, rtol=1e-6)


def test_a_zero_weight_drops_its_skill():
    np.testing.assert_allclose(compose(QS, [0.0, 1.0, 0.0], 0.3), QS[1], rtol=1e-14)
    with_inf = QS.copy()
    with_inf[0] = np.inf  # a dropped skill's values never enter the sum
    expected = compose(QS[1:], [0.4, 0.6], 0.3)
    np.testing.assert_allclose(compose(with_inf, [0.0, 0.4, 0.6], 0.3), expected)


@pytest.mark.parametrize("scale", [1e4, -1e4])
def test_stable_for_q_over_tau_up_to_1e4(scale):
    tau = 0.01
    qs = np.array([[scale * tau], [scale * tau - 0.02]])
    weights = np.array([0.25, 0.75])
    expected = scale * tau + tau * np.log(0.25 + 0.75 * np.exp(-2.0))
    for values in (qs, torch.from_numpy(qs)):
        result = np.asarray(compose(values, weights, tau))
        assert np.isfinite(result).all()
        np.testing.assert_allclose(result, [expected], rtol=1e-12)


def test_weights_are_normalised_to_sum_one():
    np.testing.assert_allclose(compose(QS, 3 * W, 0.4), compose(QS, W, 0.4), rtol=1e-14)
    np.testing.assert_allclose(compose(QS, [1, 1, 1], 0.4), compose(QS, [1 / 3] * 3, 0.4))


@pytest.mark.parametrize(
    "weights",
    [[1e308, 1e308, 1e308], [1.7e308, 0.0, 1.7e308], [5e-324, 5e-324, 0.0], [1e-300, 2e-300, 0.0]],
)
def test_any_finite_weights_are_normalised_without_overflow(weights):
    expected = np.array(weights) / max(weights)
    expected = expected / expected.sum()
    np.testing.assert_allclose(check_weights(weights, 3), expected, rtol=1e-15)
    for values in (QS, torch.from_numpy(QS)):
        result = np.asarray(compose(values, weights, 0.4))
        np.testing.assert_allclose(result, compose(QS, expected, 0.4), rtol=1e-14)


def test_huge_per_sample_weights_are_normalised_without_overflow():
    per_sample = np.array([[1e308, 1.0, 0.0, 3.0], [1e308, 3.0, 1e308, 1.0], [0.0] * 4])
    normalised = np.array([[0.5, 0.25, 0.0, 0.75], [0.5, 0.75, 1.0, 0.25], [0.0] * 4])
    np.testing.assert_allclose(check_weights(per_sample, 3), normalised, rtol=1e-15)
    together = compose(QS, per_sample, 0.6)
    assert np.isfinite(together).all()
    np.testing.assert_allclose(together, compose(QS, normalised, 0.6), rtol=1e-14)


@pytest.mark.parametrize(
    ("weights", "message"),
    [
        (["a", 1, 2], "weights must be numbers, one per skill"),
        ([0.5, -0.1, 0.6], r"-0.1"),
        ([0.5, np.nan, 0.5], "nan"),
        ([0.5, np.inf, 0.5], "inf"),
        ([0.0, 0.0, 0.0], "not all 0"),
        ([0.5, 0.5], "3 numbers, one per skill"),
        ([[0.5, 0.5, 0.0]], "3 numbers, one per skill"),
    ],
)
def test_bad_weights_are_refused_with_their_value(weights, message):
    for values in (QS, torch.from_numpy(QS)):
        with pytest.raises(ValueError, match=message):
            compose(values, weights, 0.5)


@pytest.mark.parametrize("tau", [0, -1.0, np.inf, np.nan])
def test_bad_tau_is_refused(tau):
    with pytest.raises(ValueError, match="tau must be a finite number > 0"):
        compose(QS, W, tau)


def test_weights_may_differ_per_sample():
    per_sample = RNG.dirichlet(np.ones(3), size=4).T  # [3 skills, 4 samples]
    together = compose(QS, per_sample, 0.6)
    for i in range(4):
        np.testing.assert_allclose(together[i], compose(QS[:, i], per_sample[:, i], 0.6))
    torch_together = compose(torch.from_numpy(QS), per_sample, 0.6)
    np.testing.assert_allclose(torch_together.numpy(), together, rtol=1e-13)
    with pytest.raises(ValueError, match="do not fit Q-values"):
        compose(QS, per_sample[:, :3], 0.6)
    bad = per_sample.copy()
    bad[:, 2] = 0.0
    with pytest.raises(ValueError, match="not all 0"):
        compose(QS, bad, 0.6)
