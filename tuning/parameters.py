"""Which noise levels are free, tied or fixed, and how the tuning coordinates map to them.

A block's tuning parameters are its noise levels, as :mod:`jaxins.noise_levels` declares
them (the same tree the reconstruction runs).  Each one is a :class:`Parameter`:

* **free** or **fixed** (``free=False``): a fixed parameter keeps its ``value``;
* **tied** (default) or **per-axis** (``per_axis=True``): one level shared by the three axes
  (one quaternion process-noise level, one gyro-bias random-walk level, ...) or one per axis;
* an unconstrained coordinate: the natural log of the standard deviation;
* a Gaussian prior on that coordinate, centred on ``value`` (the reference: the declared
  default, the level measured on the record or a user's number) with standard deviation
  ``prior_sd`` (natural-log units: ``ln 10`` is one decade; ``inf`` for a flat prior).  The
  prior is what keeps a direction the data cannot see (the bias random walk of the vertical
  gyro, a process noise whose truth is zero) from running off to zero or infinity: there the
  posterior stays at the reference with the prior's width, and
  :class:`tuning.optimize.BlockFit` reports it as not identified.

:meth:`ParameterSet.values` maps the coordinates ``u`` to the block's levels (a dict of
arrays, one per axis, keyed like :class:`jaxins.noise_levels.AttitudeNoise` /
:class:`~jaxins.noise_levels.TranslationNoise`), and :meth:`ParameterSet.levels` to the
block's noise-level tuple that :func:`jaxins.noise_levels.apply_attitude_levels` writes into
the filter: the gradient of the likelihood is taken with respect to that tree.

Not tunable here: the priors of the states (without a heading aid the navigation x axis is
*defined* by the initial heading, so the likelihood is flat in it), the gates (a gate that
depends on the parameters makes the likelihood discontinuous).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from jaxins import noise_levels as nl

__all__ = [
    "DECADE",
    "DEFAULT_FREE",
    "TERMS",
    "Parameter",
    "ParameterSet",
    "Term",
    "attitude_parameters",
    "block_terms",
    "default_free",
    "translation_parameters",
]

DECADE = nl.DECADE
AXES = ("x", "y", "z")
Block = Literal["attitude", "translation"]


class Term(NamedTuple):
    """A tuning parameter as the declaration has it (:mod:`jaxins.noise_levels`).

    Attributes:
        size: number of axes (3, or 1 for the depth gauge).
        unit: SI unit of the value.
        needs: what it needs (``"accel_bias_states"``, ``"depth"``, ``"rest"``) or None.

    Every term is a positive standard deviation, tuned as its natural log.
    """

    size: int
    unit: str
    needs: str | None


def block_terms(block: str) -> dict[str, Term]:
    """The block's noise levels as the declaration has them now, in its order."""
    return {
        e.name: Term(e.properties.axes, e.unit, e.properties.needs)
        for e in nl.entries()
        if e.block == block
    }


def default_free(block: str) -> tuple[str, ...]:
    """The levels the declaration marks free by default (the white noises, the bias walks
    the data see and the measurement noises)."""
    return tuple(e.name for e in nl.entries() if e.block == block and e.properties.free)


#: per block, every noise level of the declaration (:func:`block_terms` at import)
TERMS: dict[str, dict[str, Term]] = {block: block_terms(block) for block in nl.BLOCKS}
#: per block, the levels free by default (:func:`default_free` at import)
DEFAULT_FREE: dict[str, tuple[str, ...]] = {block: default_free(block) for block in nl.BLOCKS}

_NEEDS = {
    "accel_bias_states": ("accel_bias", "the accelerometer-bias states"),
    "depth": ("depth", "depth samples"),
    "rest": ("zupt", "zero-velocity updates (a rest)"),
}


@dataclass(frozen=True)
class Parameter:
    """One tuning parameter (see the module docstring).

    Attributes:
        name: the noise level (a field of the block's tuple in :mod:`jaxins.noise_levels`).
        value: reference value in SI units (a number, or one per axis); the starting point
            of the fit and the centre of the prior.
        free: estimated (True) or held at ``value``.
        per_axis: one level per axis instead of one tied level (levels with 3 axes).
        prior_sd: standard deviation of the Gaussian prior on its natural log.
    """

    name: str
    value: float | tuple[float, ...]
    free: bool = True
    per_axis: bool = False
    prior_sd: float = DECADE


@dataclass(frozen=True)
class ParameterSet:
    """A block's tuning parameters, every noise level of the block, and the map from the
    unconstrained vector ``u`` to the block's levels.

    ``u`` holds, for each free parameter in order, one coordinate (tied) or one per axis
    (per-axis): natural logs of standard deviations.  :attr:`labels` names them.
    ``accel_bias``, ``depth``, ``zupt``: whether the block has the accelerometer-bias
    states, depth samples and zero-velocity updates (a level that needs one that is absent
    cannot be free).
    """

    block: Block
    parameters: tuple[Parameter, ...]
    accel_bias: bool = True
    depth: bool = True
    zupt: bool = True

    def __post_init__(self) -> None:
        terms = block_terms(self.block)
        names = [p.name for p in self.parameters]
        if sorted(names) != sorted(terms):
            missing = sorted(set(terms) - set(names))
            extra = sorted(set(names) - set(terms))
            raise ValueError(
                f"the {self.block} block's parameters must be its noise levels "
                f"({', '.join(terms)}), each once; missing {missing}, unknown {extra}"
            )
        for p in self.parameters:
            term = terms[p.name]
            if p.free and term.needs is not None:
                flag, what = _NEEDS[term.needs]
                if not getattr(self, flag):
                    raise ValueError(f"{p.name!r} needs {what}, so it cannot be free here")
            value = np.broadcast_to(np.asarray(p.value, dtype=float), (term.size,))
            if not np.all(np.isfinite(value)) or np.any(value <= 0):
                raise ValueError(f"{p.name} must be positive, got {p.value}")
            if not (p.prior_sd > 0):
                raise ValueError(f"the prior sd of {p.name} must be positive, got {p.prior_sd}")
            if p.free and p.per_axis and term.size == 1:
                raise ValueError(f"{p.name} has a single axis; it cannot be per-axis")
            if p.free and not p.per_axis and np.ptp(value) > 0:
                raise ValueError(f"{p.name} is tied across axes; give one value")

    # ----------------------------------------------------------------------------------------
    # layout of u

    @property
    def terms(self) -> dict[str, Term]:
        return block_terms(self.block)

    def _width(self, p: Parameter) -> int:
        return self.terms[p.name].size if p.per_axis else 1

    @property
    def free(self) -> tuple[Parameter, ...]:
        """The free parameters, in the order of ``u``."""
        return tuple(p for p in self.parameters if p.free)

    @property
    def size(self) -> int:
        """Length of ``u``."""
        return sum(self._width(p) for p in self.free)

    @property
    def labels(self) -> tuple[str, ...]:
        """One name per coordinate of ``u``: ``accel_sigma`` or ``accel_sigma[x]``."""
        out = []
        for p in self.free:
            w = self._width(p)
            out += [p.name] if w == 1 else [f"{p.name}[{a}]" for a in AXES[:w]]
        return tuple(out)

    @property
    def reference(self) -> Float[np.ndarray, " k"]:
        """``u`` at the reference values (centre of the prior)."""
        return self.coordinates()

    def coordinates(
        self, values: Mapping[str, float | Sequence[float]] | None = None
    ) -> Float[np.ndarray, " k"]:
        """``u`` at ``values`` (per free name: one number, or one per axis; SI units),
        default the references."""
        parts = []
        for p in self.free:
            if values is None:
                v = self._axes(p)
            else:
                v = np.broadcast_to(
                    np.asarray(values[p.name], dtype=float), (self.terms[p.name].size,)
                )
            parts.append(np.log(v[: self._width(p)]))
        return np.concatenate(parts) if parts else np.zeros(0)

    @property
    def prior_sd(self) -> Float[np.ndarray, " k"]:
        """Prior standard deviation per coordinate of ``u``."""
        return np.array([p.prior_sd for p in self.free for _ in range(self._width(p))])

    def _axes(self, p: Parameter) -> np.ndarray:
        return np.broadcast_to(np.asarray(p.value, dtype=float), (self.terms[p.name].size,))

    # ----------------------------------------------------------------------------------------
    # u -> levels

    def fixed_values(self) -> dict[str, Float[np.ndarray, " a"]]:
        """Every parameter's ``value`` per axis (shape ``(axes,)``, SI units)."""
        return {p.name: self._axes(p).copy() for p in self.parameters}

    def values(
        self,
        u: Float[Array, " k"],
        fixed: Mapping[str, Float[Array, " a"]] | None = None,
    ) -> dict[str, Float[Array, " a"]]:
        """Every level per axis (shape ``(axes,)``, SI units), in the declaration's order:
        the free ones from ``u``, the others from ``fixed`` (default :meth:`fixed_values`)."""
        u = jnp.asarray(u)
        fixed = self.fixed_values() if fixed is None else fixed
        given, i = {}, 0
        for p in self.parameters:
            size = self.terms[p.name].size
            if p.free:
                w = self._width(p)
                given[p.name] = jnp.broadcast_to(jnp.exp(u[i : i + w]), (size,))
                i += w
            else:
                given[p.name] = jnp.asarray(fixed[p.name], dtype=u.dtype if u.size else float)
        return {name: given[name] for name in self.terms}

    def levels(
        self, u: Float[Array, " k"], fixed: Mapping[str, Float[Array, " a"]] | None = None
    ) -> nl.AttitudeNoise | nl.TranslationNoise:
        """The block's noise-level tuple at ``u`` (:meth:`values` as the declaration's
        :class:`~jaxins.noise_levels.AttitudeNoise` or
        :class:`~jaxins.noise_levels.TranslationNoise`)."""
        cls = nl.AttitudeNoise if self.block == "attitude" else nl.TranslationNoise
        return cls(**self.values(u, fixed))

    def log_prior(
        self,
        u: Float[Array, " k"],
        reference: Float[Array, " k"] | None = None,
        prior_sd: Float[Array, " k"] | None = None,
    ) -> Float[Array, ""]:
        """Gaussian log-prior of ``u`` (without its normalising constant); flat where
        ``prior_sd`` is infinite.  ``reference``, ``prior_sd``: default the set's own."""
        u = jnp.asarray(u)
        if u.size == 0:
            return jnp.zeros(())
        reference = self.reference if reference is None else reference
        prior_sd = self.prior_sd if prior_sd is None else prior_sd
        z = (u - jnp.asarray(reference)) / jnp.asarray(prior_sd)
        return -0.5 * jnp.sum(z * z)

    def layout(self) -> ParameterSet:
        """The set with its numbers replaced by placeholders: what is free, tied and where,
        but not the values (hashable; compiled functions are shared between sets with the
        same layout, the values travel as arrays)."""
        parameters = tuple(dataclasses.replace(p, value=1.0, prior_sd=1.0) for p in self.parameters)
        return dataclasses.replace(self, parameters=parameters)

    def file_values(self, u: Float[np.ndarray, " k"]) -> dict[str, float | list[float]]:
        """Every level at ``u`` for the params file (:mod:`jaxins.params_file`): one number
        where the axes agree, else one per axis (SI units)."""
        out: dict[str, float | list[float]] = {}
        for name, v in self.values(np.asarray(u, dtype=float)).items():
            v = np.asarray(v, dtype=float)
            out[name] = float(v[0]) if np.all(v == v[0]) else v.tolist()
        return out

    def held(self, u: Float[np.ndarray, " k"], names: Sequence[str]) -> ParameterSet:
        """The set with the free levels ``names`` held at their values at ``u``."""
        values = self.values(np.asarray(u, dtype=float))
        parameters = tuple(
            dataclasses.replace(p, free=False, value=_as_value(values[p.name]))
            if p.name in names and p.free
            else p
            for p in self.parameters
        )
        return dataclasses.replace(self, parameters=parameters)

    def with_values(self, values: Mapping[str, float | Sequence[float]]) -> ParameterSet:
        """The same set with new reference values (e.g. a fit's result as the next start)."""
        parameters = tuple(
            dataclasses.replace(p, value=_as_value(values[p.name])) if p.name in values else p
            for p in self.parameters
        )
        return dataclasses.replace(self, parameters=parameters)


def _as_value(v) -> float | tuple[float, ...]:
    arr = np.asarray(v, dtype=float)
    if arr.ndim == 0 or np.all(arr == arr.ravel()[0]):
        return float(arr.ravel()[0])
    return tuple(float(x) for x in arr.ravel())


def _make(
    block: Block,
    *,
    free: Sequence[str] | None,
    per_axis: Sequence[str],
    values: Mapping[str, float | Sequence[float]] | None,
    prior_sd: Mapping[str, float] | None,
    **flags: bool,
) -> ParameterSet:
    terms = block_terms(block)
    values = dict(values or {})
    prior_sd = dict(prior_sd or {})
    if free is None:  # the declaration's, less what this block cannot see
        free = tuple(
            n
            for n in default_free(block)
            if terms[n].needs is None or flags.get(_NEEDS[terms[n].needs][0], True)
        )
    for what, names in (("free", free), ("per_axis", per_axis), ("values", values)):
        for name in names:
            if name not in terms:
                raise ValueError(
                    f"{what}: {name!r} is not a tuning parameter of the {block} block; "
                    f"known: {', '.join(terms)}"
                )
    declared = getattr(nl.NOISE_PROPERTIES, block)
    parameters = tuple(
        Parameter(
            name=name,
            value=_as_value(values.get(name, getattr(declared, name).default)),
            free=name in free,
            per_axis=name in per_axis,
            prior_sd=float(prior_sd.get(name, getattr(declared, name).prior_sd)),
        )
        for name in terms
    )
    return ParameterSet(block=block, parameters=parameters, **flags)


def attitude_parameters(
    *,
    accel_bias: bool = True,
    free: Sequence[str] | None = None,
    per_axis: Sequence[str] = (),
    values: Mapping[str, float | Sequence[float]] | None = None,
    prior_sd: Mapping[str, float] | None = None,
) -> ParameterSet:
    """Tuning parameters of the attitude block (its levels in :mod:`jaxins.noise_levels`).

    Args:
        accel_bias: the 10-state block with accelerometer biases (as the reconstruction uses
            for launches).
        free: names to estimate (default :data:`DEFAULT_FREE`); the others are fixed.
        per_axis: names tuned per axis instead of tied.
        values: reference values, SI units (default: the declared defaults).
        prior_sd: prior standard deviations of the natural logs (default: the declaration's,
            one decade).
    """
    return _make(
        "attitude",
        free=free,
        per_axis=per_axis,
        values=values,
        prior_sd=prior_sd,
        accel_bias=accel_bias,
    )


def translation_parameters(
    *,
    depth: bool = True,
    zupt: bool = True,
    free: Sequence[str] | None = None,
    per_axis: Sequence[str] = (),
    values: Mapping[str, float | Sequence[float]] | None = None,
    prior_sd: Mapping[str, float] | None = None,
) -> ParameterSet:
    """Tuning parameters of the translation block; arguments as :func:`attitude_parameters`,
    with ``depth``/``zupt`` whether the record has depth samples and rests."""
    return _make(
        "translation",
        free=free,
        per_axis=per_axis,
        values=values,
        prior_sd=prior_sd,
        depth=depth,
        zupt=zupt,
    )
