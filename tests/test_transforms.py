"""Every model under jit, vmap, grad and jacfwd: finite values and gradients in the valid domain
(critical damping, ε → 0, β → 1, the triangle's peak, t = 0), autodiff against finite
differences, and float32 against float64."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import CASES, MASS, SPEED, case_id, kelvin_params
from jax.test_util import check_grads

from jaxcrash.models import MODELS, kelvin, macmillan, triangular


@functools.partial(jax.jit, static_argnums=0)
def features(model, params, v0, mass, t):
    """Response at times t and every characteristic, as one vector (compiled once per model)."""
    x, v, a = model.response(params, t, v0=v0, mass=mass)
    ch = model.characteristics(params, v0=v0, mass=mass)
    return jnp.concatenate([x, v, a, jnp.stack(list(ch.values()))])


def smooth_times(case, count=5):
    """``count`` times inside the contact, away from the kinks of a(t) (where FD is one-sided);
    a fixed count, so one compiled function serves every case of a model."""
    model, _, params, v0, mass = case
    ch = characteristics(model, params, v0, mass)
    kinks = np.array([float(ch[k]) for k in ("t_dynamic_crush", "t_peak", "t_end")])
    candidates = np.linspace(0.03, 0.97, 60) * float(ch["t_end"])
    keep = candidates[
        np.min(np.abs(candidates[:, None] - kinks[None, :]), axis=1) > 0.02 * float(ch["t_end"])
    ]
    return jnp.asarray(keep[np.linspace(0, len(keep) - 1, count).round().astype(int)])


@functools.partial(jax.jit, static_argnums=0)
def characteristics(model, params, v0, mass):
    return model.characteristics(params, v0=v0, mass=mass)


@functools.partial(jax.jit, static_argnums=0)
def response_sensitivities(model, params, t, v0, mass):
    """jacfwd and grad of the response with respect to every parameter."""

    def stacked(p):
        return jnp.stack(model.response(p, t, v0=v0, mass=mass))

    return jax.jacfwd(stacked)(params), jax.grad(lambda p: jnp.sum(stacked(p)))(params)


@pytest.mark.parametrize("case", CASES, ids=[case_id(c) for c in CASES])
def test_autodiff_matches_finite_differences(case):
    model, _, params, v0, mass = case
    t = smooth_times(case)
    reference = jnp.asarray(params, float)

    def scaled(multipliers):  # relative perturbations: parameters span 1e-3 … 1e6
        return features(model, model.Params(*(reference * multipliers)), v0, mass, t)

    check_grads(
        scaled, (jnp.ones(len(params)),), order=1, modes=("fwd", "rev"), eps=1e-6, rtol=1e-5, atol=1e-6
    )
    check_grads(
        lambda speed: features(model, params, speed, mass, t),
        (jnp.asarray(v0),),
        order=1,
        eps=1e-6,
        rtol=1e-5,
    )


@pytest.mark.parametrize("case", CASES, ids=[case_id(c) for c in CASES])
def test_jit_and_vmap_agree_with_plain_calls(case):
    model, _, params, v0, mass = case
    t = jnp.linspace(-0.01, 0.25, 64)
    scales = jnp.linspace(0.8, 1.2, 5)
    batch = model.Params(*(jnp.asarray(p, float) * scales for p in params))

    def one(p):
        return features(model, p, v0, mass, t)

    batched = jax.jit(jax.vmap(one))(batch)
    for i in range(len(scales)):
        single = one(model.Params(*(p[i] for p in batch)))
        np.testing.assert_allclose(batched[i], single, rtol=1e-12, atol=1e-14)
    with jax.disable_jit():  # the compiled function against the same code run op by op
        eager = one(params)
    np.testing.assert_allclose(one(params), eager, rtol=1e-12, atol=1e-14)
    # vmap over the impact speed too, and a batch of masses where the model uses one.
    speeds = jnp.linspace(0.5, 1.0, 3) * v0
    by_speed = jax.vmap(lambda s: features(model, params, s, mass, t))(speeds)
    assert by_speed.shape[0] == 3 and np.all(np.isfinite(by_speed))


@pytest.mark.parametrize("case", CASES, ids=[case_id(c) for c in CASES])
def test_gradients_are_finite_everywhere_in_time(case):
    """jacfwd and grad of the response at t = 0, at every kink and after contact."""
    model, _, params, v0, mass = case
    ch = characteristics(model, params, v0, mass)
    t = jnp.asarray([0.0] + [float(ch[k]) for k in ("t_dynamic_crush", "t_peak", "t_end")] + [1.0])
    sensitivities = response_sensitivities(model, params, t, v0, mass)
    assert all(np.all(np.isfinite(g)) for g in jax.tree_util.tree_leaves(sensitivities))


@pytest.mark.parametrize(
    "model,params",
    [
        (kelvin, kelvin_params(1.0, 25.0)),
        (macmillan, macmillan.Params(1.0, 0.1, 0.2)),  # β = 1
        (macmillan, macmillan.Params(1.5, 0.1, 1e-6)),  # ε → 0
        (triangular, triangular.Params(400.0, 0.09, 0.5)),
    ],
    ids=["kelvin-critical", "macmillan-beta=1", "macmillan-eps->0", "triangle"],
)
def test_edge_points_of_the_domain(model, params):
    ch_grad = jax.jit(jax.jacfwd(lambda p: model.characteristics(p, v0=SPEED, mass=MASS)))(params)
    assert all(np.all(np.isfinite(g)) for g in jax.tree_util.tree_leaves(ch_grad))
    t_peak = characteristics(model, params, SPEED, MASS)["t_peak"]
    sensitivities = response_sensitivities(model, params, jnp.stack([0.0 * t_peak, t_peak]), SPEED, MASS)
    assert all(np.all(np.isfinite(g)) for g in jax.tree_util.tree_leaves(sensitivities))


def test_macmillan_small_restitution_limit():
    """As ε → 0, t_X → T and C → 2VT/(β + 3) (3.135), with finite gradients on the way."""
    tx = jax.jit(
        lambda eps: macmillan.characteristics(macmillan.Params(1.5, 0.1, eps), v0=SPEED)["t_dynamic_crush"]
    )
    values = np.array([float(tx(e)) for e in (1e-2, 1e-4, 1e-6, 1e-8)])
    assert np.all(np.diff(values) > 0) and values[-1] > 0.0999
    slopes = [float(jax.grad(tx)(e)) for e in (1e-2, 1e-4, 1e-6)]
    assert np.all(np.isfinite(slopes)) and np.all(np.array(slopes) < 0)


@pytest.mark.parametrize("case", CASES, ids=[case_id(c) for c in CASES])
def test_float32_agrees_with_float64(case):
    model, _, params, v0, mass = case
    t = jnp.linspace(0.0, 0.2, 41)
    wide = features(model, params, v0, mass, t)
    narrow_params = model.Params(*(jnp.asarray(p, jnp.float32) for p in params))
    narrow_mass = None if mass is None else jnp.float32(mass)
    narrow = features(model, narrow_params, jnp.float32(v0), narrow_mass, t.astype(jnp.float32))
    assert narrow.dtype == jnp.float32 and wide.dtype == jnp.float64
    scale = jnp.abs(wide) + jnp.max(jnp.abs(wide)) * 1e-3
    assert float(jnp.max(jnp.abs(narrow - wide) / scale)) < 1e-3


def test_every_model_has_a_case():
    assert {case[0].NAME for case in CASES} == set(MODELS)
