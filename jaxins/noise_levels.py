"""The noise levels of the launch problem, declared once: a pytree and its properties.

The cascade has nine noise levels (SI units, one value per axis):

=========================  ===========  ===========================================
attitude block             unit         enters
=========================  ===========  ===========================================
``gyro_noise_density``     rad/s/√Hz    ``Q`` of the quaternion (angle random walk)
``gyro_bias_walk``         rad/s/√s     ``Q`` of the gyro biases
``accel_bias_walk``        m/s²/√s      ``Q`` of the accelerometer biases (10 states)
``accel_sigma``            m/s²         ``R`` of the gravity update, per sample
translation block
``position_noise``         m/√s         ``Q`` of the position
``accel_noise_density``    m/s²/√Hz     ``Q`` of the velocity (velocity random walk)
``accel_bias_walk``        m/s²/√s      ``Q`` of the residual accelerometer biases
``depth_sigma``            m            ``R`` of the depth update, per gauge sample
``zupt_sigma``             m/s          ``R`` of the zero-velocity update
=========================  ===========  ===========================================

:class:`NoiseLevels` holds their values (arrays of shape ``(axes,)``);
:data:`NOISE_PROPERTIES` is the tree of the same shape holding what each one is
(:class:`NoiseProperties`: its default, which record channel measures it at the rests, whether
``jaxins tune`` frees it by default, its prior; the unit, help and plausible range come from
:data:`jaxins.parameter_properties.PROPERTIES`).  Everything else is generated from these two:
the command line's noise options (:func:`noise_options`), the params file's entries
(:func:`jaxins.params_file.read_params_file`), the tuning layout
(:class:`tuning.parameters.ParameterSet`, which differentiates with respect to a
:class:`NoiseLevels`), and the filters' ``Q`` and ``R`` (:func:`apply_noise_levels`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from typing import Any, NamedTuple

from jaxins.parameter_properties import PROPERTIES

__all__ = [
    "ACCEL_BIAS_WALK",
    "BLOCKS",
    "DECADE",
    "NOISE_PROPERTIES",
    "AttitudeNoise",
    "NoiseLevels",
    "NoiseProperties",
    "TranslationNoise",
    "apply_attitude_levels",
    "apply_noise_levels",
    "apply_translation_levels",
    "axis_items",
    "default_levels",
    "entries",
    "level_axes",
    "levels_from_mapping",
    "levels_to_mapping",
    "noise_options",
]

STANDARD_GRAVITY = 9.80665
#: one decade, in natural-log units: the default prior standard deviation of a level
DECADE = math.log(10.0)
BLOCKS = ("attitude", "translation")


class AttitudeNoise(NamedTuple):
    """The attitude block's noise levels (each an array of 3 per-axis values)."""

    gyro_noise_density: Any
    gyro_bias_walk: Any
    accel_bias_walk: Any
    accel_sigma: Any


class TranslationNoise(NamedTuple):
    """The translation block's noise levels (3 per-axis values; ``depth_sigma`` one)."""

    position_noise: Any
    accel_noise_density: Any
    accel_bias_walk: Any
    depth_sigma: Any
    zupt_sigma: Any


class NoiseLevels(NamedTuple):
    """The noise levels of both blocks (a pytree; SI units)."""

    attitude: AttitudeNoise
    translation: TranslationNoise


class NoiseProperties(NamedTuple):
    """What one noise level is.

    Attributes:
        default: its value where neither the user nor the record gives one, SI units (the
            paper's Table 1 for the white noises, the gauge's 1.6 m).
        axes: 3 (one per body axis) or 1.
        measured: the record channel whose white noise at the rests gives the level
            (``"gyro"``, ``"accel"``, ``"depth"``; :func:`jaxins.reconstruct.prepare`), or
            None: the default stands.
        raised_by: the record channel whose bias random walk at the rests raises the level
            above its default, never below (``"gyro"``, ``"accel"``;
            :func:`jaxins.rest_noise.rest_bias_walk`): a launch's rests resolve a walk only
            well above the default's size, so a record shows that it is worse, not better.
        free: ``jaxins tune`` estimates it by default.
        prior_sd: the tuning prior's standard deviation of its natural log, where the record
            did not measure it (a measured level gets ``TuneSettings.allan_prior_sd``).
        needs: the state or measurement it needs: ``"accel_bias_states"`` (10-state
            attitude block), ``"depth"`` (depth samples), ``"rest"`` (zero-velocity updates),
            or None.
    """

    default: float
    axes: int = 3
    measured: str | None = None
    raised_by: str | None = None
    free: bool = False
    prior_sd: float = DECADE
    needs: str | None = None


#: a MEMS accelerometer's bias random walk, m/s²/√s (0.1 mg/√s): over the minute of a launch
#: its bias wanders by about its Allan floor.  The one real unit here, the ADIS16405's 10,000 s
#: at rest (``../shared/data/real/static``), has an Allan deviation of 2.2e-3 to 3.2e-3 m/s² at
#: 10 to 80 s, that of a walk of 1.2e-3 to 1.6e-3 at 10 s and 0.45e-3 to 0.6e-3 at 80 s.
#: Carried as nearly constant (1e-5, before stop 38), its wander made the final inclination's
#: σ too small on launches with its noise (``experiments/real_noise.py``)
ACCEL_BIAS_WALK = 1e-3

NOISE_PROPERTIES = NoiseLevels(
    attitude=AttitudeNoise(
        gyro_noise_density=NoiseProperties(math.radians(0.5) / 60.0, measured="gyro", free=True),
        gyro_bias_walk=NoiseProperties(1e-5, raised_by="gyro", free=True),
        accel_bias_walk=NoiseProperties(
            ACCEL_BIAS_WALK, raised_by="accel", needs="accel_bias_states"
        ),
        accel_sigma=NoiseProperties(
            0.0006 * STANDARD_GRAVITY * math.sqrt(100.0), measured="accel", free=True
        ),
    ),
    translation=TranslationNoise(
        position_noise=NoiseProperties(1e-3),
        accel_noise_density=NoiseProperties(0.0006 * STANDARD_GRAVITY, measured="accel", free=True),
        accel_bias_walk=NoiseProperties(ACCEL_BIAS_WALK, raised_by="accel", free=True),
        depth_sigma=NoiseProperties(1.6, axes=1, measured="depth", free=True, needs="depth"),
        zupt_sigma=NoiseProperties(0.01, free=True, needs="rest"),
    ),
)


class Entry(NamedTuple):
    """One noise level of the declaration, as :func:`entries` lists them."""

    block: str
    name: str
    properties: NoiseProperties

    @property
    def unit(self) -> str:
        return PROPERTIES[self.name].unit

    @property
    def help(self) -> str:
        return PROPERTIES[self.name].help


def entries(properties: NoiseLevels | None = None) -> Iterator[Entry]:
    """Every noise level, block by block in the declaration's order (``properties``:
    default :data:`NOISE_PROPERTIES`)."""
    properties = NOISE_PROPERTIES if properties is None else properties
    for block in BLOCKS:
        tree = getattr(properties, block)
        for name, props in zip(tree._fields, tree, strict=True):
            yield Entry(block, name, props)


def level_axes(block: str) -> dict[str, int]:
    """The noise levels of ``block``, in the declaration's order, and how many axes each
    has."""
    return {e.name: e.properties.axes for e in entries() if e.block == block}


def axis_items(value: Any, axes: int, *, what: str) -> list[Any]:
    """``value`` as the list of its items: one for every axis, or one per axis (a list or
    tuple of ``axes``); one sentence naming ``what`` otherwise.  The one rule of the
    settings, the params file and :func:`levels_from_mapping`."""
    items = list(value) if isinstance(value, list | tuple) else [value]
    if len(items) not in (1, axes):
        raise ValueError(f"{what} needs one value or {axes}, got {len(items)}")
    return items


def default_levels(properties: NoiseLevels | None = None) -> NoiseLevels:
    """The declared defaults, as float64 numpy arrays of shape ``(axes,)``."""
    import numpy as np

    return _map(lambda e: np.full(e.properties.axes, e.properties.default), properties)


def _map(fun, properties: NoiseLevels | None = None) -> NoiseLevels:
    properties = NOISE_PROPERTIES if properties is None else properties
    blocks = {}
    for block in BLOCKS:
        tree = getattr(properties, block)
        blocks[block] = type(tree)(
            *(fun(Entry(block, n, p)) for n, p in zip(tree._fields, tree, strict=True))
        )
    return NoiseLevels(**blocks)


def levels_from_mapping(
    values: Mapping[str, Mapping[str, Any]], base: NoiseLevels | None = None
) -> NoiseLevels:
    """``base`` (default :func:`default_levels`) with the values of ``{block: {name: v}}``
    written in; ``v`` is one number (every axis) or one per axis.  Unknown names raise
    ValueError."""
    import numpy as np

    base = default_levels() if base is None else base
    for block, names in values.items():
        if block not in BLOCKS:
            raise ValueError(f"unknown block {block!r}; known: {', '.join(BLOCKS)}")
        known = tuple(level_axes(block))
        for name in names:
            if name not in known:
                raise ValueError(
                    f"{name!r} is not a noise level of the {block} block; known: {', '.join(known)}"
                )

    def one(e: Entry):
        current = getattr(getattr(base, e.block), e.name)
        if e.name not in values.get(e.block, {}):
            return current
        v = np.asarray(values[e.block][e.name], dtype=float)
        what = f"{e.block}.{e.name}"
        if v.ndim > 1:
            raise ValueError(f"{what} needs one value or {e.properties.axes}, got {v.size}")
        items = axis_items(v.tolist(), e.properties.axes, what=what)
        return np.broadcast_to(np.asarray(items, dtype=float), (e.properties.axes,)).copy()

    return _map(one)


def levels_to_mapping(levels: NoiseLevels) -> dict[str, dict[str, float | list[float]]]:
    """``{block: {name: value}}``: one number where the axes agree, else one per axis."""
    import numpy as np

    out: dict[str, dict[str, float | list[float]]] = {b: {} for b in BLOCKS}
    for e in entries():
        v = np.asarray(getattr(getattr(levels, e.block), e.name), dtype=float).reshape(-1)
        out[e.block][e.name] = float(v[0]) if np.all(v == v[0]) else v.tolist()
    return out


def apply_attitude_levels(attitude, levels: AttitudeNoise):
    """The attitude block's :class:`jaxins.ekf.EKFParams` with ``Q`` and the gravity
    update's ``R`` built from ``levels`` (pure JAX, differentiable in ``levels``).

    ``Q = diag(σ²)`` over ``[gyro white (3), gyro-bias walk (3), accel-bias walk (3)]``, the
    last three only in the 10-state block; ``R = diag(accel_sigma²)``: exactly what
    :func:`jaxins.attitude.attitude_params` builds from the same scalars.  The 13-state
    block's velocity noise (not a noise level) is kept as it is.
    """
    import jax.numpy as jnp

    walks = (levels.gyro_noise_density, levels.gyro_bias_walk, levels.accel_bias_walk)
    q = jnp.concatenate([jnp.asarray(w) for w in walks])[: attitude.Q.shape[0]]
    Q = attitude.Q.at[: q.shape[0], : q.shape[0]].set(jnp.diag(q**2))
    gravity, *others = attitude.measurements
    gravity = gravity._replace(R=jnp.diag(jnp.asarray(levels.accel_sigma) ** 2))
    return attitude._replace(Q=Q, measurements=(gravity, *others))


def apply_translation_levels(translation, levels: TranslationNoise):
    """The translation block's :class:`jaxins.ekf.EKFParams` (depth, then ZUPT) with ``Q``
    and ``R`` built from ``levels``, as :func:`jaxins.translation.translation_params` does."""
    import jax.numpy as jnp

    walks = (levels.position_noise, levels.accel_noise_density, levels.accel_bias_walk)
    q = jnp.concatenate([jnp.asarray(w) for w in walks])
    # the gauge's lag and transient, where they are states, keep their own (a constant and
    # jaxins.translation.GAUGE_TRANSIENT_NOISE)
    variance = jnp.concatenate([q**2, jnp.diagonal(translation.Q)[q.shape[0] :]])
    depth, zupt = translation.measurements
    return translation._replace(
        Q=jnp.diag(variance),
        measurements=(
            depth._replace(R=jnp.diag(jnp.asarray(levels.depth_sigma) ** 2)),
            zupt._replace(R=jnp.diag(jnp.asarray(levels.zupt_sigma) ** 2)),
        ),
    )


def apply_noise_levels(attitude, translation, levels: NoiseLevels):
    """Both blocks' parameters (as :func:`jaxins.reconstruct.prepare` builds them) with their
    ``Q`` and ``R`` from ``levels`` (:func:`apply_attitude_levels`,
    :func:`apply_translation_levels`)."""
    return (
        apply_attitude_levels(attitude, levels.attitude),
        apply_translation_levels(translation, levels.translation),
    )


class NoiseOption(NamedTuple):
    """A command-line option that sets one noise level (in each block that has it)."""

    flag: str
    name: str
    blocks: tuple[str, ...]
    help: str


def noise_options(properties: NoiseLevels | None = None) -> tuple[NoiseOption, ...]:
    """One ``--name`` option per noise-level name; a name both blocks have (the
    accelerometer-bias walk) sets both."""
    blocks: dict[str, list[str]] = {}
    first: dict[str, Entry] = {}
    for e in entries(properties):
        blocks.setdefault(e.name, []).append(e.block)
        first.setdefault(e.name, e)
    out = []
    for name, e in first.items():
        default = f"{e.properties.default:g}"
        if e.properties.measured:
            default = f"the record's {e.properties.measured} noise at rest, else {default}"
        both = "both blocks; " if len(blocks[name]) > 1 else ""
        text = f"{e.help}, {e.unit} ({both}default: {default})"
        out.append(NoiseOption("--" + name.replace("_", "-"), name, tuple(blocks[name]), text))
    return tuple(out)
