"""kfjax.core.scan: the automatic chunk length and the checkpointed scan against a plain scan."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kfjax.core.scan import AUTO_CHECKPOINT_MIN_STEPS, auto_chunk, checkpointed_scan

jax.config.update("jax_enable_x64", True)


@pytest.mark.parametrize("n", [4096, 24000, 60000, 240000, 720000, 4099, 20014, 999983])
def test_auto_chunk_is_a_divisor_near_sqrt_when_there_is_one(n):
    c = auto_chunk(n)
    root = np.sqrt(n)
    divisors = [d for d in range(int(np.ceil(root / 2)), int(2 * root) + 1) if n % d == 0]
    if divisors:
        assert n % c == 0
        assert abs(c - root) == min(abs(d - root) for d in divisors)
    else:  # 4099 and 999983 are prime, 20014 = 2 * 10007: the remainder scan
        assert c == int(np.ceil(root))
    assert auto_chunk(AUTO_CHECKPOINT_MIN_STEPS - 1) is None


def _step(c, x):
    s, v = c
    v = v + 0.01 * jnp.sin(s) * x[0] + 1e-3 * x[1]
    s = s + 0.01 * v
    return (s, v), s[:1] * v[1:2]


@pytest.mark.parametrize("chunk", [None, 25, 37, "auto"])
def test_checkpointed_scan_equals_a_plain_scan_with_its_gradient(chunk):
    xs = jnp.asarray(np.random.default_rng(0).normal(size=(5000, 2, 3)))

    def total(a, chunk):
        (s, v), ys = checkpointed_scan(_step, (a * jnp.ones(3), jnp.zeros(3)), xs, chunk=chunk)
        return jnp.sum(s) + jnp.sum(v) + jnp.sum(ys ** 2)

    ref = jax.value_and_grad(lambda a: total(a, None))(0.3)
    got = jax.jit(jax.value_and_grad(lambda a: total(a, chunk)))(0.3)
    np.testing.assert_allclose(got[0], ref[0], rtol=1e-13)
    np.testing.assert_allclose(got[1], ref[1], rtol=1e-12)
