"""The paper's open-loop cascade (its Figure 2): attitude block, then translation block.

The attitude filter runs first over the whole record; its posterior attitude and gyro biases
become inputs of the translation filter.  Nothing feeds back from translation to attitude.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float

from jaxins import ekf
from jaxins.attitude import (
    ATTITUDE_STATE,
    AttitudeDynamics,
    GravityMeasurement,
    HeadingMeasurement,
    MagnetometerMeasurement,
    VelocityBoundMeasurement,
)
from jaxins.translation import (
    DepthMeasurement,
    TranslationDynamics,
    TranslationInput,
    ZeroVelocityMeasurement,
)

__all__ = [
    "CascadeResult",
    "attitude_models",
    "run_attitude",
    "run_cascade",
    "run_translation",
    "translation_input",
    "translation_input_at",
    "translation_models",
    "zero_velocity_observations",
]


class CascadeResult(NamedTuple):
    """Both blocks' outputs and the inputs the translation block was given."""

    attitude: ekf.FilterResult
    translation: ekf.FilterResult
    translation_input: TranslationInput


def attitude_models(
    *, magnetometer: bool = False, heading_only: bool = False, velocity: bool = False
) -> tuple:
    """Dynamics and measurement models of the attitude block, in the order of
    :func:`jaxins.attitude.attitude_params`: gravity, then the optional magnetometer (the
    full field, or with ``heading_only`` :class:`jaxins.attitude.HeadingMeasurement`), then
    the 13-state block's velocity bound (:class:`jaxins.attitude.VelocityBoundMeasurement`)."""
    measurements = (GravityMeasurement(),)
    if magnetometer:
        mag = HeadingMeasurement() if heading_only else MagnetometerMeasurement()
        measurements = (*measurements, mag)
    if velocity:
        measurements = (*measurements, VelocityBoundMeasurement())
    return AttitudeDynamics(), measurements


def translation_models(
    *, depth: bool = True, zupt: bool = False, paper_form: bool = False
) -> tuple:
    """Dynamics and measurement models of the translation block, in the order of
    :func:`jaxins.translation.translation_params`: depth, then ZUPT."""
    measurements = ()
    if depth:
        measurements = (*measurements, DepthMeasurement())
    if zupt:
        measurements = (*measurements, ZeroVelocityMeasurement())
    return TranslationDynamics(paper_form=paper_form), measurements


def zero_velocity_observations(
    rest: Bool[ArrayLike, "*n"], *, dtype: jnp.dtype | None = None
) -> Float[Array, "*n 3"]:
    """ZUPT observations: ``[0, 0, 0]`` where ``rest`` is true, NaN (no update) elsewhere
    (of a record, or of one sample)."""
    rest = jnp.asarray(rest, dtype=bool)
    return jnp.where(rest[..., None], 0.0, jnp.nan) * jnp.ones(3, dtype=dtype)


def run_attitude(
    params: ekf.EKFParams,
    t: Float[ArrayLike, " n"],
    gyro: Float[ArrayLike, "n 3"],
    accel: Float[ArrayLike, "n 3"],
    *,
    magnetic: Float[ArrayLike, "n 3"] | None = None,
    store: str = "full",
    unroll: int = 1,
) -> ekf.FilterResult:
    """The attitude block over a record (rad/s gyro, m/s² specific force, body axes)."""
    dynamics, measurements = attitude_models(magnetometer=magnetic is not None)
    observations = (jnp.asarray(accel),)
    if magnetic is not None:
        observations = (*observations, jnp.asarray(magnetic))
    return ekf.filter(
        dynamics,
        measurements,
        params,
        jnp.asarray(t),
        jnp.asarray(gyro),
        observations,
        store=store,
        unroll=unroll,
    )


def translation_input(
    gyro: Float[ArrayLike, "n 3"],
    accel: Float[ArrayLike, "n 3"],
    attitude_states: Float[Array, "n _"],
) -> TranslationInput:
    """Inputs of the translation block from the attitude block's states (filtered or smoothed).

    The interval ending at sample ``k`` runs from attitude ``k-1`` to attitude ``k`` (the first
    interval has zero length); the body rate has the gyro bias estimated at ``k`` removed.
    One sample's: :func:`translation_input_at`.
    """
    states = jnp.asarray(attitude_states)
    previous = jnp.concatenate([states[:1], states[:-1]], axis=0)
    return translation_input_at(jnp.asarray(gyro), jnp.asarray(accel), previous, states)


def translation_input_at(
    gyro: Float[ArrayLike, "... 3"],
    accel: Float[ArrayLike, "... 3"],
    previous_state: Float[Array, "... _"],
    state: Float[Array, "... _"],
) -> TranslationInput:
    """The translation block's input over the interval from the attitude state
    ``previous_state`` to ``state`` (:func:`translation_input`, one sample or a batch)."""
    a = ATTITUDE_STATE
    omega = jnp.asarray(gyro) - state[..., a.gyro_bias]
    q_start, q_end = previous_state[..., a.quaternion], state[..., a.quaternion]
    return TranslationInput(accel=jnp.asarray(accel), omega=omega, q_start=q_start, q_end=q_end)


def run_translation(
    params: ekf.EKFParams,
    t: Float[ArrayLike, " n"],
    inputs: TranslationInput,
    *,
    depth: Float[ArrayLike, " n"] | None = None,
    rest: Bool[ArrayLike, " n"] | None = None,
    paper_form: bool = False,
    store: str = "full",
    unroll: int = 1,
) -> ekf.FilterResult:
    """The translation block: depth updates where ``depth`` is finite (m, positive down),
    zero-velocity updates where ``rest`` is true."""
    dynamics, measurements = translation_models(
        depth=depth is not None, zupt=rest is not None, paper_form=paper_form
    )
    observations = ()
    if depth is not None:
        observations = (*observations, jnp.asarray(depth)[:, None])
    if rest is not None:
        observations = (
            *observations,
            zero_velocity_observations(rest, dtype=inputs.accel.dtype),
        )
    return ekf.filter(
        dynamics,
        measurements,
        params,
        jnp.asarray(t),
        inputs,
        observations,
        store=store,
        unroll=unroll,
    )


def run_cascade(
    attitude_params: ekf.EKFParams,
    translation_params: ekf.EKFParams,
    t: Float[ArrayLike, " n"],
    gyro: Float[ArrayLike, "n 3"],
    accel: Float[ArrayLike, "n 3"],
    *,
    depth: Float[ArrayLike, " n"] | None = None,
    rest: Bool[ArrayLike, " n"] | None = None,
    magnetic: Float[ArrayLike, "n 3"] | None = None,
    paper_form: bool = False,
    store: str = "full",
) -> CascadeResult:
    """Attitude block, then translation block fed by its posterior (open loop, Figure 2).

    ``translation_params`` must hold measurement parameters for exactly the aids given:
    depth (when ``depth`` is not None), then ZUPT (when ``rest`` is not None).
    """
    if store == "final":
        raise ValueError("the cascade needs the attitude at every step; use store='full'")
    attitude = run_attitude(attitude_params, t, gyro, accel, magnetic=magnetic, store=store)
    inputs = translation_input(gyro, accel, attitude.x_post)
    translation = run_translation(
        translation_params,
        t,
        inputs,
        depth=depth,
        rest=rest,
        paper_form=paper_form,
        store=store,
    )
    return CascadeResult(attitude, translation, inputs)
