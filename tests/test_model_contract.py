"""The model contract (``jaxcrash.models._protocol``), checked on every registered model at run
time: the parts exist and agree with each other, ``response`` gives (x, v, a) shaped like t with
v(0) = v0, ``characteristics`` gives exactly the keys of ``CHARACTERISTIC_UNITS``,
``barrier_params`` gives a pulse of the restitution it was asked for with ΔV = −v0(1 + ε), and
``response`` jits and differentiates (gradients against central finite differences in float64).

The oracles are independent of the closed forms under test: the restitution and ΔV of a barrier
pulse are read off the response itself (the free-flight velocity after contact, and the
trapezoid integral of its acceleration), and the derivatives are finite differences of the
function's own values.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxcrash import models
from jaxcrash.models import (
    CHARACTERISTIC_UNITS,
    FITTABLE,
    FREE_FORM,
    MODELS,
    PAIR_ELEMENTS,
    ModelError,
    ModelKind,
)

V0 = 56.0 / 3.6
MASS = 1500.0
#: Models whose pulse is plastic whatever restitution ``barrier_params`` is asked for: Campbell's
#: spring has no rebound (§3.1.1, ε = 0).
PLASTIC = {"campbell"}
#: The registered models at collection time (a test may register a throwaway one for itself).
NAMES = [*MODELS, *PAIR_ELEMENTS, *FREE_FORM]  # pair elements and free-form models follow it as well


def _mass(model):
    return MASS if model.NEEDS_MASS else None


def _float64_params(model, restitution=0.2):
    params = model.barrier_params(v0=V0, mass=MASS, restitution=restitution)
    return model.Params(*(jnp.asarray(value, jnp.float64) for value in params))


@pytest.mark.parametrize("name", NAMES)
def test_parts_exist_and_agree(name):
    model = models.get(name)
    assert name == model.NAME
    assert isinstance(model.NEEDS_MASS, bool)
    assert issubclass(model.Params, tuple) and model.Params._fields
    assert tuple(model.PARAM_UNITS) == model.Params._fields
    for part in ("response", "characteristics", "barrier_params"):
        assert callable(getattr(model, part))
    if name in FITTABLE:
        assert set(model.BOUNDS) == set(model.Params._fields)
        assert all(low < high for low, high in model.BOUNDS.values())
        assert callable(model.initial_params)
    # The optional part comes whole or not at all.
    assert hasattr(model, "extra_quantities") == hasattr(model, "EXTRA_UNITS")


@pytest.mark.parametrize("name", NAMES)
def test_response_is_shaped_like_t_and_starts_at_v0(name):
    model = models.get(name)
    with jax.enable_x64(True):
        params = _float64_params(model)
        for t in (
            jnp.linspace(-0.01, 0.2, 23),
            jnp.linspace(-0.02, 0.25, 12).reshape(3, 4),
            jnp.asarray(0.0),
        ):
            x, v, a = model.response(params, t, v0=V0, mass=_mass(model))
            assert x.shape == v.shape == a.shape == t.shape
        x0, v0, a0 = (float(q) for q in model.response(params, jnp.asarray(0.0), v0=V0, mass=_mass(model)))
        assert x0 == 0.0
        assert v0 == pytest.approx(V0, rel=1e-12)
        # Before contact the vehicle approaches at v0, undecelerated.
        x, v, a = model.response(params, jnp.asarray([-0.02, -0.005]), v0=V0, mass=_mass(model))
        np.testing.assert_allclose(np.asarray(v), V0, rtol=1e-12)
        np.testing.assert_allclose(np.asarray(x), V0 * np.array([-0.02, -0.005]), rtol=1e-12)
        np.testing.assert_array_equal(np.asarray(a), 0.0)


GRID_MODELS = [name for name in NAMES if hasattr(models.get(name), "response_on_grid")]


def test_the_grid_forms_are_there():
    assert {"kelvin", "campbell"} <= set(GRID_MODELS)


@pytest.mark.parametrize("name", GRID_MODELS)
@pytest.mark.parametrize("restitution", [0.05, 0.3, 0.7])
def test_the_response_on_a_grid_is_the_response_at_its_samples(name, restitution):
    """The optional ``response_on_grid`` (and ``sampled_response``, which the sweeps call)
    against ``response`` at the same times, jitted and vmapped over two impact speeds."""
    from jaxcrash.models._protocol import sampled_response

    model = models.get(name)
    with jax.enable_x64(True):
        params = _float64_params(model, restitution)
        for n, dt in ((1, 1e-4), (5, 2e-3), (2001, 1e-4), (3000, 7e-5)):
            speeds = jnp.asarray([V0, 0.6 * V0])
            grid = jax.jit(
                jax.vmap(
                    lambda v0, n=n, dt=dt: sampled_response(model, params, n, dt, v0=v0, mass=_mass(model))
                )
            )(speeds)
            t = jnp.arange(n) * dt
            for row, v0 in enumerate(speeds):
                closed = model.response(params, t, v0=v0, mass=_mass(model))
                for got, expected in zip(grid, closed):
                    scale = float(np.abs(expected).max())
                    np.testing.assert_allclose(got[row], expected, rtol=1e-12, atol=1e-12 * scale)


#: Record clocks (first time, step) of 2000 samples: pre-impact samples, a start after contact
#: began, a step that is no round number, and a record that ends before contact.
RECORD_CLOCKS = [(-0.05, 1e-4), (-0.01234, 1.3e-4), (0.003, 1e-4), (-1.0, 1e-4)]


@pytest.mark.parametrize("name", GRID_MODELS)
def test_the_response_on_a_record_clock_is_the_response_at_its_samples(name):
    """``response_on_grid`` at a record's own sample times, which start before (or after) the
    impact: values and Jacobian against ``response`` at the same times, jitted. A clock read
    from text has its impact sample at exactly 0, a computed one a rounding away from it, where
    the pulse may jump (Kelvin's −cV/m): the samples' own times decide contact on both sides."""
    from jaxcrash.models._protocol import sampled_response

    model = models.get(name)
    n = 2000
    with jax.enable_x64(True):
        params = _float64_params(model, 0.3)
        values = jnp.stack([jnp.asarray(v) for v in params])
        t_end = float(model.characteristics(params, v0=V0, mass=_mass(model))["t_end"])

        def on_grid(values, t, dt):
            return jnp.stack(
                sampled_response(model, model.Params(*values), n, dt, v0=V0, mass=_mass(model), t=t)
            )

        def closed(values, t, dt):
            return jnp.stack(model.response(model.Params(*values), t, v0=V0, mass=_mass(model)))

        forms = [jax.jit(f) for f in (on_grid, closed, jax.jacfwd(on_grid), jax.jacfwd(closed))]
        for t_first, dt in RECORD_CLOCKS:
            computed = t_first + np.arange(n) * dt
            for t in (computed, np.round(computed, 7)):
                # A sample at t_end (a round 0.11 s or 0.07 s here) sits on the contact's kink,
                # where the derivatives are one-sided and the forms take different sides.
                smooth = ~np.isclose(t, t_end, rtol=0.0, atol=1e-12)
                got, expected, got_jacobian, expected_jacobian = (f(values, t, dt) for f in forms)
                pairs = [(got, expected), (got_jacobian[:, smooth], expected_jacobian[:, smooth])]
                for grid_form, reference_form in pairs:
                    for series, reference in zip(np.asarray(grid_form), np.asarray(reference_form)):
                        scale = max(float(np.abs(reference).max()), 1e-300)
                        np.testing.assert_allclose(series, reference, rtol=1e-11, atol=1e-11 * scale)


@pytest.mark.parametrize("name", NAMES)
def test_characteristics_have_the_protocol_keys(name):
    model = models.get(name)
    with jax.enable_x64(True):
        found = model.characteristics(_float64_params(model), v0=V0, mass=_mass(model))
    assert list(found) == list(CHARACTERISTIC_UNITS)
    assert all(jnp.shape(value) == () for value in found.values())
    if hasattr(model, "extra_quantities"):
        with jax.enable_x64(True):
            extra = model.extra_quantities(_float64_params(model), v0=V0, mass=_mass(model))
        assert list(extra) == list(model.EXTRA_UNITS)
        assert all(jnp.shape(value) == () for value in extra.values())


@pytest.mark.parametrize("name", [name for name in NAMES if models.get(name).NEEDS_MASS])
def test_a_missing_mass_is_an_error_with_a_kind(name):
    model = models.get(name)
    params = _float64_params(model)
    with pytest.raises(ModelError, match="needs the vehicle mass") as raised:
        model.response(params, jnp.linspace(0.0, 0.1, 5), v0=V0)
    assert raised.value.kind is ModelKind.MISSING_MASS
    assert isinstance(raised.value, ValueError)


def test_an_unknown_model_is_an_error_with_a_kind():
    with pytest.raises(ModelError, match="unknown model 'nope'") as raised:
        models.get("nope")
    assert raised.value.kind is ModelKind.UNKNOWN_MODEL
    assert all(name in str(raised.value) for name in NAMES)


@pytest.mark.parametrize("restitution", [0.1, 0.3])
@pytest.mark.parametrize("name", NAMES)
def test_barrier_params_give_that_restitution(name, restitution):
    model = models.get(name)
    expected = 0.0 if name in PLASTIC else restitution
    with jax.enable_x64(True):
        params = _float64_params(model, restitution)
        found = model.characteristics(params, v0=V0, mass=_mass(model))
        t_end = float(found["t_end"])
        # The response's own free flight after contact and the integral of its acceleration.
        t = jnp.linspace(-0.001, t_end, 40_001)
        _, v, a = model.response(params, t, v0=V0, mass=_mass(model))
        _, v_after, a_after = model.response(
            params, jnp.asarray([t_end + 0.01, t_end + 0.1]), v0=V0, mass=_mass(model)
        )
    a = np.asarray(a)
    integral = float(np.sum(0.5 * np.diff(np.asarray(t)) * (a[1:] + a[:-1])))
    np.testing.assert_array_equal(np.asarray(a_after), 0.0)
    np.testing.assert_allclose(np.asarray(v_after), -V0 * expected, rtol=1e-9, atol=1e-9)
    assert float(found["restitution"]) == pytest.approx(expected, abs=1e-9)
    assert float(found["delta_v"]) == pytest.approx(-V0 * (1.0 + expected), rel=1e-9)
    # Trapezoid rule on 40 000 steps (and a jump at t_end for the plastic spring): 1e-4.
    assert integral == pytest.approx(-V0 * (1.0 + expected), rel=1e-4)
    assert float(np.asarray(v)[-1]) == pytest.approx(-V0 * expected, abs=1e-9 * V0)


def _times(t_end):
    # An irregular grid over the whole pulse (before, in and after contact) that keeps clear of
    # the kinks at the end of contact and at the model's phase changes.
    return jnp.asarray(np.sort(np.random.default_rng(7).uniform(-0.01, 1.3 * t_end, 29)))


#: The relative step of the finite differences, per model where 1e-6 is too small: forcecrush's
#: t(x) is a sum of 4097 terms whose rounding (≈ 1e-13 of the value) a 1e-6 step would amplify.
FD_STEP = {"forcecrush": 1e-5}


def _finite_differences(function, params, step=1e-6):
    """Central differences of ``function`` in each field of ``params`` (relative step), and the
    derivative's natural scale |f|/|p| per field: the finite differences' rounding noise is
    about 1e-10 of it, and a derivative that vanishes is compared against that."""
    base = jax.tree.leaves(function(params))
    magnitude = max(float(np.max(np.abs(np.nan_to_num(np.asarray(leaf))))) for leaf in base)
    columns, scales = [], []
    for i, value in enumerate(params):
        h = step * abs(float(value))
        up = function(params._replace(**{params._fields[i]: value + h}))
        down = function(params._replace(**{params._fields[i]: value - h}))
        columns.append(jax.tree.map(lambda u, d, h=h: (np.asarray(u) - np.asarray(d)) / (2 * h), up, down))
        scales.append(magnitude / abs(float(value)))
    return columns, scales


def _assert_close(gradient, finite, scale, what):
    np.testing.assert_allclose(
        np.asarray(gradient), np.asarray(finite), rtol=2e-6, atol=1e-7 * scale, err_msg=what
    )


@pytest.mark.parametrize("name", NAMES)
def test_response_jits_and_its_gradients_match_finite_differences(name):
    model = models.get(name)
    with jax.enable_x64(True):
        params = _float64_params(model)
        t = _times(float(model.characteristics(params, v0=V0, mass=_mass(model))["t_end"]))

        def response(p):
            return model.response(p, t, v0=V0, mass=_mass(model))

        jitted = jax.jit(response)
        for eager, compiled in zip(response(params), jitted(params)):
            # rtol 1e-10: XLA may sum long reductions (forcecrush's t(x)) in another order.
            np.testing.assert_allclose(np.asarray(compiled), np.asarray(eager), rtol=1e-10, atol=1e-12)
        jacobian = jax.jit(jax.jacrev(response))(params)  # (x, v, a), each a Params of columns
        for k, quantity in enumerate("xva"):
            finite, scales = _finite_differences(lambda p, k=k: jitted(p)[k], params, FD_STEP.get(name, 1e-6))
            for i, field in enumerate(model.Params._fields):
                _assert_close(jacobian[k][i], finite[i], scales[i], f"d{quantity}/d{field}")


@pytest.mark.parametrize("name", NAMES)
def test_characteristics_gradients_match_finite_differences(name):
    model = models.get(name)
    with jax.enable_x64(True):
        params = _float64_params(model)

        def characteristics(p):
            return model.characteristics(p, v0=V0, mass=_mass(model))

        jitted = jax.jit(characteristics)
        jacobian = jax.jit(jax.jacfwd(characteristics))(params)
        for key in CHARACTERISTIC_UNITS:
            finite, scales = _finite_differences(
                lambda p, key=key: jitted(p)[key], params, FD_STEP.get(name, 1e-6)
            )
            for i, field in enumerate(model.Params._fields):
                if math.isfinite(float(finite[i])):
                    _assert_close(jacobian[key][i], finite[i], scales[i], f"d{key}/d{field}")
