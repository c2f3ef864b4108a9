"""A continuous-discrete extended Kalman filter as pure functions under ``lax.scan``.

The filter follows the paper's eqs. 1 to 8:

* **predict** (eqs. 3 to 5): over each sample interval the state is integrated with the full
  nonlinear ``f`` and the covariance with ``Ṗ = F P + P Fᵀ + G Q Gᵀ``, jointly, by one
  classical Runge-Kutta (RK4) step, the noise term ``G Q Gᵀ`` taken once per step at the
  state half a step on.  ``F = ∂f/∂x`` comes from :func:`jax.jacfwd`.
* **update** (eqs. 6 to 8): for each measurement model in turn, with the gain from a Cholesky
  solve of the innovation covariance ``S = H P Hᵀ + R`` (never an explicit inverse) and the
  Joseph form ``P⁺ = (I - K H) P (I - K H)ᵀ + K R Kᵀ``, symmetrised.
* after the updates the model's constraint is applied: the state is put back on its
  manifold and the covariance carried along, ``P ← T P Tᵀ`` (for the attitude block: the
  quaternion renormalised and its covariance moved to the tangent space at the new estimate).
* last, where the model has one, its covariance bound ``bound_covariance(x, P, theta)``
  (for the attitude block without a heading aid: the heading's variance capped by a
  zero-innovation pseudo-measurement, so that it cannot grow without bound over long records).

:func:`smooth` is the Rauch-Tung-Striebel smoother of a stored run; :func:`filter_smooth`
runs both and stores of each sample only what the caller asks for, smoothing a long record
by segments (its memory then grows by that alone).

Models are static (hashable objects whose methods are traced), parameters are a pytree
(:class:`EKFParams`), so ``jax.jit``, ``jax.grad`` and ``jax.vmap`` apply to :func:`filter`
with respect to the noise levels, the initial state and the model constants.

Sample ``k`` of a record is the mean input over the interval ``(t[k-1], t[k]]``; the filter
predicts over that interval with input ``u[k]`` and then updates with the measurements
stamped ``t[k]``.  A NaN anywhere in a measurement row means "no measurement at this step".
The first sample only initialises: ``x0, P0`` are the prior at ``t[0]`` and measurements at
``t[0]`` update them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple, Protocol

import jax
import jax.numpy as jnp
from jax import lax
from jaxtyping import Array, Bool, Float, PyTree

from jaxins._linalg import (
    cho_solve,
    cholesky,
    matmul,
    matvec,
    solve_lower,
    state_unroll_limit,
)

__all__ = [
    "DynamicsModel",
    "EKFParams",
    "FilterResult",
    "MeasurementInfo",
    "MeasurementModel",
    "MeasurementParams",
    "SmoothedRun",
    "SmootherResult",
    "diagonal",
    "filter",
    "filter_smooth",
    "predict",
    "smooth",
    "update",
]


class DynamicsModel(Protocol):
    """What :func:`filter` needs of a process model (a hashable, static object).

    ``u`` is the input of the current interval (a pytree of arrays), ``s ∈ [0, 1]`` the
    fraction of the interval elapsed (for inputs that vary within it), ``theta`` the model's
    constants from :attr:`EKFParams.dynamics`.

    Three optional members let :func:`predict` skip arithmetic the model's structure makes
    zero (the prediction is most of a filter step's cost):

    * ``coupled_states: int`` (or a function of the state's dimension ``d`` giving it): only
      the first ``coupled_states`` components of ``f`` depend on ``x`` (the rest, e.g.
      random-walk biases, are rows of zeros in ``F``), so ``F P`` is formed for those rows
      only, and the rest's own block of ``P`` grows by the noise alone (RK4's stages carry
      the coupled rows' blocks only);
    * ``coupled_columns: int`` (or a function of ``d``): those rows depend only on the
      first ``coupled_columns`` components of ``x`` (e.g. not on an accelerometer bias that
      only a measurement reads), so ``F`` is differentiated along them and ``F P`` summed
      over them only (at least along the coupled rows' own components);
    * ``noise_covariance(x, u, s, theta, Q)``: ``G Q Gᵀ`` written out for the model's ``G``
      (by default it is formed from :meth:`noise_input`).

    A third optional member changes the filter, not only its cost:

    * ``bound_covariance(x, P, theta) -> P``: applied to the posterior of every step after the
      updates and the constraint (e.g. a zero-innovation pseudo-measurement capping the
      variance of a direction no measurement sees,
      :meth:`jaxins.attitude.AttitudeDynamics.bound_covariance`); it must leave the mean
      alone and keep ``P`` symmetric positive semi-definite.
    """

    def f(self, x: Array, u: PyTree, s: Array, theta: PyTree) -> Array:
        """State derivative ``ẋ = f(x, u)`` (eq. 11 without its noise)."""
        ...

    def noise_input(self, x: Array, u: PyTree, s: Array, theta: PyTree) -> Array:
        """``G`` of ``ẋ = f + G w`` with white ``w`` of spectral density ``EKFParams.Q``."""
        ...

    def null_space(self, x: Array) -> Array:
        """``(d, r)`` orthonormal directions in which the covariance is zero by construction
        (the quaternion's norm direction); ``(d, 0)`` when there are none."""
        ...

    def constrain(self, x_prior: Array, x_post: Array) -> tuple[Array, Array]:
        """Put the updated state back on its manifold.

        Returns the constrained state and the matrix ``T`` that carries the covariance
        along, ``P ← T P Tᵀ``.  ``T`` may be ``(r, r)`` with ``r < d``: it then acts on the
        leading ``r`` components and the rest are left as they are (``(0, 0)`` for an
        unconstrained state).
        """
        ...


class MeasurementModel(Protocol):
    """What :func:`filter` needs of a measurement model (a hashable, static object)."""

    def h(self, x: Array, u: PyTree, theta: PyTree) -> Array:
        """Predicted measurement ``h(x)`` (eq. 18 without its noise)."""
        ...

    def valid(self, z: Array, u: PyTree, theta: PyTree) -> Bool[Array, ""]:
        """Whether the measurement ``z`` may be used at all at this step (a gate)."""
        ...

    # Optional: ``innovation(z, x, u, theta) -> (ν, H)``, the innovation and its Jacobian
    # given directly (a heading read from a vector turned by the state's own attitude); ``h``
    # then only supplies a finite stand-in for missing rows, and ``R`` is
    # ``(len(ν), len(ν))``.  Optional: ``project_gain(x, K) -> K``, a gain restricted to
    # some directions (the heading only); the Joseph form keeps ``P`` exact for it.
    # Optional: ``noise(x, u, theta) -> (m, m)``, added to ``R`` at the prior state (a noise
    # that grows with the state, as a depth read at an uncertain instant does with speed).


class MeasurementParams(NamedTuple):
    """Parameters of one measurement model.

    Attributes:
        R: measurement noise covariance ``(m, m)`` in the measurement's units squared.
        nis_gate: reject an update whose normalised innovation squared exceeds this
            (``inf`` disables the innovation gate).
        theta: the model's constants (pytree), passed to ``h`` and ``valid``.
    """

    R: Float[Array, "m m"]
    nis_gate: Float[Array, ""] | float = math.inf
    theta: PyTree = None


class EKFParams(NamedTuple):
    """Everything a filter run can be differentiated with respect to.

    Attributes:
        x0: prior mean at ``t[0]``.
        P0: prior covariance at ``t[0]`` (the paper's eq. 2 sets it to Q; a prior from what
            is known at the start is the better choice and matters for the likelihood).
        Q: spectral density of the process noise ``w`` (units of ``G w`` squared per second).
        dynamics: constants of the dynamics model (pytree).
        measurements: one :class:`MeasurementParams` per measurement model.
    """

    x0: Float[Array, " d"]
    P0: Float[Array, "d d"]
    Q: Float[Array, "k k"]
    dynamics: PyTree = None
    measurements: tuple[MeasurementParams, ...] = ()


class MeasurementInfo(NamedTuple):
    """Per-step record of one measurement model's updates (leading axis: samples).

    ``innovation`` is the paper's residue (eq. 25), ``z - h(x⁻)``; it and ``S`` are NaN-free
    even where no measurement was present (they hold the values at ``z = h(x⁻)``).
    """

    innovation: Float[Array, "n m"]
    S: Float[Array, "n m m"]
    nis: Float[Array, " n"]
    present: Bool[Array, " n"]
    accepted: Bool[Array, " n"]
    gain_norm: Float[Array, " n"]
    loglik: Float[Array, " n"]


class FilterResult(NamedTuple):
    """Output of :func:`filter` (leading axis: samples).

    With ``store="marginal"`` the covariance fields hold only their diagonals ``(n, d)``;
    with ``store="final"`` the per-step fields are empty and only ``x_final``, ``P_final`` and
    ``loglik`` are meaningful.  ``transition[k]`` is the state-transition matrix ``Φ`` of the
    prediction into step ``k`` (only with ``store="full"``, for :func:`smooth`).
    """

    x_prior: Float[Array, "n d"]
    P_prior: Float[Array, "n d d"] | Float[Array, "n d"]
    x_post: Float[Array, "n d"]
    P_post: Float[Array, "n d d"] | Float[Array, "n d"]
    measurements: tuple[MeasurementInfo, ...]
    loglik: Float[Array, ""]
    x_final: Float[Array, " d"]
    P_final: Float[Array, "d d"]
    transition: Float[Array, "n d d"] | None = None


class SmootherResult(NamedTuple):
    """Output of :func:`smooth`: smoothed means and covariances (leading axis: samples)."""

    x: Float[Array, "n d"]
    P: Float[Array, "n d d"]


def _symmetrize(P: Array) -> Array:
    return 0.5 * (P + P.T)


def predict(
    model: DynamicsModel,
    x: Float[Array, " d"],
    P: Float[Array, "d d"],
    u: PyTree,
    dt: Float[Array, ""],
    Q: Float[Array, "k k"],
    theta: PyTree,
    *,
    transition: bool = False,
) -> tuple[Float[Array, " d"], Float[Array, "d d"], Float[Array, "d d"] | None]:
    """One RK4 step of ``ẋ = f`` and ``Ṗ = F P + P Fᵀ + G Q Gᵀ`` over ``dt`` (eqs. 3 to 5),
    the noise term ``G Q Gᵀ`` taken once, at the state half a step on (the midpoint rule).

    With ``transition=True`` the state-transition matrix ``Φ`` of the linearised dynamics
    (``Φ̇ = F Φ``, ``Φ(0) = I``) is integrated alongside, for the smoother; otherwise the
    third value returned is None.
    """

    d = x.shape[0]
    rows = getattr(model, "coupled_states", d)
    rows = rows(d) if callable(rows) else rows
    cols = getattr(model, "coupled_columns", d)
    # at least the coupled rows' own columns (the blocks below assume it; more is exact)
    cols = max(cols(d) if callable(cols) else cols, rows)

    def noise_covariance(x, s):
        if hasattr(model, "noise_covariance"):
            return model.noise_covariance(x, u, s, theta, Q)
        G = model.noise_input(x, u, s, theta)
        return matmul(G, matmul(Q, G.T))

    half = 0.5 * dt
    # the noise integral ∫ G Q Gᵀ over the step by the midpoint rule: u is held over the
    # step, so only the state moves G, and one evaluation at the state half a step on
    # differs from RK4's four by O(dt³) per step (XLA shares f(x) with the first stage)
    N = noise_covariance(x + half * model.f(x, u, 0.0, theta), 0.5)
    # P by blocks: A (the coupled rows' own), B (theirs with the rest), C (the rest's own).
    # F's rows below `rows` are zero, so Ċ = N_C over the whole step, Ḃ = (F P)_B + N_B and
    # Ȧ = (F P)_A + (F P)_Aᵀ + N_A: RK4 needs its stages for A and B only (written as
    # blocks, not as zeros in full matrices: explicit zeros made XLA's loop about twice as
    # slow)
    c, k = rows, cols - rows
    A, N_A = P[:c, :c], _symmetrize(N[:c, :c])
    B, C, N_B, N_C = P[:c, c:], P[c:, c:], N[:c, c:], _symmetrize(N[c:, c:])

    def derivative(x, A, B, C, s):
        # F's columns past `cols` are zero too: differentiated along the first `cols` only
        F = jax.jacfwd(lambda head: model.f(jnp.concatenate([head, x[cols:]]), u, s, theta)[:c])(
            x[:cols]
        )
        # F P over P's first `cols` rows, its A and B columns as two products (faster than
        # one in lanes, jaxins._lanes): [A; B's first k columns, transposed] and [B; C's
        # first k rows]
        FP_A = matmul(F, jnp.concatenate([A, B[:, :k].T]) if k else A)
        dA = FP_A + FP_A.T + N_A
        dB = matmul(F, jnp.concatenate([B, C[:k]]) if k else B) + N_B if c < d else None
        if transition and cols < d:
            F = jnp.concatenate([F, jnp.zeros((c, d - cols), F.dtype)], axis=1)
        if transition and c < d:
            F = jnp.concatenate([F, jnp.zeros((d - c, d), F.dtype)])
        return model.f(x, u, s, theta), dA, dB, F

    def stage(h, kx, kA, kB):
        return x + h * kx, A + h * kA, None if kB is None else B + h * kB, C + h * N_C

    k1x, k1A, k1B, F1 = derivative(x, A, B, C, 0.0)
    k2x, k2A, k2B, F2 = derivative(*stage(half, k1x, k1A, k1B), 0.5)
    k3x, k3A, k3B, F3 = derivative(*stage(half, k2x, k2A, k2B), 0.5)
    k4x, k4A, k4B, F4 = derivative(*stage(dt, k3x, k3A, k3B), 1.0)
    x_new = x + dt / 6.0 * (k1x + 2.0 * (k2x + k3x) + k4x)
    P_new = A + dt / 6.0 * (k1A + 2.0 * (k2A + k3A) + k4A)  # exactly symmetric
    if c < d:
        B_new = B + dt / 6.0 * (k1B + 2.0 * (k2B + k3B) + k4B)
        upper = jnp.concatenate([P_new, B_new], axis=1)
        lower = jnp.concatenate([B_new.T, C + dt * N_C], axis=1)
        P_new = jnp.concatenate([upper, lower])
    Phi = None
    if transition:
        eye = jnp.eye(x.shape[0], dtype=x.dtype)
        k2 = matmul(F2, eye + half * F1)
        k3 = matmul(F3, eye + half * k2)
        k4 = matmul(F4, eye + dt * k3)
        Phi = eye + dt / 6.0 * (F1 + 2.0 * (k2 + k3) + k4)
    return x_new, P_new, Phi


def update(
    model: MeasurementModel,
    x: Float[Array, " d"],
    P: Float[Array, "d d"],
    z: Float[Array, " m"],
    u: PyTree,
    params: MeasurementParams,
) -> tuple[Float[Array, " d"], Float[Array, "d d"], MeasurementInfo]:
    """One measurement update (eqs. 6 to 8), skipped where ``z`` has a NaN or is gated.

    Returns the new mean and covariance and a :class:`MeasurementInfo` for this step
    (without the leading sample axis).  The log-likelihood term is that of the Gaussian
    prediction-error decomposition, ``-½ (νᵀ S⁻¹ ν + log det S + m log 2π)``, and is zero
    where the update is skipped.
    """
    zhat = model.h(x, u, params.theta)
    present = jnp.all(jnp.isfinite(z))
    # double-where: keep NaNs out of the values *and* the gradients
    z_safe = jnp.where(present, z, zhat)
    present = present & model.valid(z_safe, u, params.theta)
    own = getattr(model, "innovation", None)
    if own is None:
        H = jax.jacfwd(model.h)(x, u, params.theta)
        innovation = z_safe - zhat
    else:
        innovation, H = own(z_safe, x, u, params.theta)
    extra = getattr(model, "noise", None)
    R = params.R if extra is None else params.R + extra(x, u, params.theta)
    HP = matmul(H, P)
    S = _symmetrize(matmul(HP, H.T) + R)
    L = cholesky(S)
    K = cho_solve(L, HP).T  # K = P Hᵀ S⁻¹ (eq. 6)
    project = getattr(model, "project_gain", None)
    if project is not None:
        K = project(x, K)
    white = solve_lower(L, innovation)
    nis = jnp.sum(white * white)
    accepted = present & (nis <= params.nis_gate)
    m = innovation.shape[0]
    # the diagonal by static slices: jnp.diagonal is a gather, whose transpose (a scatter)
    # keeps XLA from compiling the gradient's loop as one kernel
    log_det = 2.0 * sum(jnp.log(L[i, i]) for i in range(m))
    loglik = -0.5 * (nis + log_det + m * math.log(2.0 * math.pi))

    # Joseph form (I - KH) P (I - KH)ᵀ + K R Kᵀ, with (I - KH) applied as low-rank updates:
    # A = (I - KH) P = P - K (HP), then A (I - KH)ᵀ + K R Kᵀ = A - (A Hᵀ - K R) Kᵀ, where
    # A Hᵀ - K R = (HP)ᵀ - K S for any K (S = H P Hᵀ + R): the expanded Joseph form
    # P - K HP - (HP)ᵀ Kᵀ + K S Kᵀ, at a d x m product instead of a d x d one
    A = P - matmul(K, HP)
    P_joseph = _symmetrize(A - matmul(HP.T - matmul(K, S), K.T))
    x_new = jnp.where(accepted, x + matvec(K, innovation), x)
    P_new = jnp.where(accepted, P_joseph, P)
    info = MeasurementInfo(
        innovation=innovation,
        S=S,
        nis=nis,
        present=present,
        accepted=accepted,
        gain_norm=jnp.where(accepted, jnp.linalg.norm(K), 0.0),
        loglik=jnp.where(accepted, loglik, 0.0),
    )
    return x_new, P_new, info


def _constrain(
    model: DynamicsModel, x_prior: Array, x_post: Array, P: Array
) -> tuple[Array, Array]:
    x, T = model.constrain(x_prior, x_post)
    r = T.shape[0]
    if r == 0:
        return x, P
    if r == P.shape[0]:
        return x, _symmetrize(matmul(matmul(T, P), T.T))
    # T acts on the leading r components only: P ← [[T P₁₁ Tᵀ, T P₁₂], [P₂₁ Tᵀ, P₂₂]]
    top = matmul(T, P[:r])
    corner = _symmetrize(matmul(top[:, :r], T.T))
    upper = jnp.concatenate([corner, top[:, r:]], axis=1)
    lower = jnp.concatenate([top[:, r:].T, P[r:, r:]], axis=1)
    return x, jnp.concatenate([upper, lower])


def diagonal(P: Float[Array, "... d d"]) -> Float[Array, "... d"]:
    """The diagonal of a (batch of) square matrices by static slices, not a gather (whose
    transpose, a scatter, keeps XLA from compiling a gradient's loop as one kernel)."""
    return jnp.stack([P[..., i, i] for i in range(P.shape[-1])], axis=-1)


def _store(P: Array, store: str) -> Array:
    return diagonal(P) if store == "marginal" else P


def _step(
    dynamics: DynamicsModel,
    measurements: tuple[MeasurementModel, ...],
    params: EKFParams,
    *,
    transition: bool,
) -> Callable:
    """One filter step as a function ``(x, P, total, dt, u, z) -> ((x⁺, P⁺, total),
    (x⁻, P⁻, infos, Φ))``: the prediction over the interval, each model's update, the
    constraint and the covariance bound (the module docstring's order)."""
    bound = getattr(dynamics, "bound_covariance", None)

    def step(x, P, total, dt_k, u_k, z_k):
        x_prior, P_prior, Phi = predict(
            dynamics, x, P, u_k, dt_k, params.Q, params.dynamics, transition=transition
        )
        x_post, P_post = x_prior, P_prior
        infos = []
        for model, z, mp in zip(measurements, z_k, params.measurements, strict=True):
            x_post, P_post, info = update(model, x_post, P_post, z, u_k, mp)
            infos.append(info)
            total = total + info.loglik
        x_post, P_post = _constrain(dynamics, x_prior, x_post, P_post)
        if bound is not None:
            P_post = bound(x_post, P_post, params.dynamics)
        return (x_post, P_post, total), (x_prior, P_prior, tuple(infos), Phi)

    return step


def filter(
    dynamics: DynamicsModel,
    measurements: tuple[MeasurementModel, ...],
    params: EKFParams,
    t: Float[Array, " n"],
    inputs: PyTree,
    observations: tuple[Float[Array, "n _"], ...],
    *,
    store: str = "full",
    unroll: int = 1,
) -> FilterResult:
    """Run the EKF over a whole record under ``lax.scan``.

    Args:
        dynamics: the process model (static).
        measurements: the measurement models (static), applied in this order at each step.
        params: noise levels, initial state and model constants (differentiable).
        t: time stamps, s, non-decreasing; ``dt = 0`` steps predict nothing.
        inputs: pytree of per-sample inputs with leading axis ``n`` (e.g. gyro rates).
        observations: one ``(n, m_j)`` array per measurement model; NaN rows are missing.
        store: ``"full"`` keeps every prior and posterior covariance, ``"marginal"`` only
            their diagonals (for long records), ``"final"`` nothing per step (for the
            likelihood and benchmarks).
        unroll: ``lax.scan`` unroll factor.

    Returns:
        A :class:`FilterResult`.
    """
    if store not in ("full", "marginal", "final"):
        raise ValueError(f"store must be 'full', 'marginal' or 'final', got {store!r}")
    if len(observations) != len(measurements) or len(params.measurements) != len(measurements):
        raise ValueError("give one observation array and one MeasurementParams per model")
    t = jnp.asarray(t)
    # steps from the stamps in their own precision (float64 stamps keep float32 runs exact)
    dt = jnp.diff(t, prepend=t[:1]).astype(jnp.asarray(params.x0).dtype)
    step_fn = _step(dynamics, measurements, params, transition=store == "full")

    def step(carry, xs):
        x, P, total = carry
        (x_post, P_post, total), (x_prior, P_prior, infos, Phi) = step_fn(x, P, total, *xs)
        if store == "final":
            out = None
        else:
            P_prior_out, P_post_out = _store(P_prior, store), _store(P_post, store)
            out = (x_prior, P_prior_out, x_post, P_post_out, infos, Phi)
        return (x_post, P_post, total), out

    # Under jax.grad only each step's carry is kept and the step recomputed on the way back:
    # about one extra forward pass of arithmetic instead of ~10 kB of stored intermediates
    # per sample (gigabytes over a long record, and slower to write than to recompute).
    step = jax.checkpoint(step, prevent_cse=False)
    x0 = jnp.asarray(params.x0)
    P0 = jnp.asarray(params.P0)
    init = (x0, P0, jnp.zeros((), dtype=x0.dtype))
    (x_final, P_final, total), out = lax.scan(
        step, init, (dt, inputs, tuple(observations)), unroll=unroll
    )
    if out is None:
        empty = jnp.zeros((0, *x0.shape), dtype=x0.dtype)
        return FilterResult(empty, empty, empty, empty, (), total, x_final, P_final, None)
    x_prior, P_prior, x_post, P_post, infos, Phi = out
    return FilterResult(x_prior, P_prior, x_post, P_post, infos, total, x_final, P_final, Phi)


def _rts(
    dynamics: DynamicsModel,
    x_post: Array,
    P_post: Array,
    x_prior_next: Array,
    P_prior_next: Array,
    Phi_next: Array,
    x_next: Array,
    P_next: Array,
) -> tuple[Array, Array, Array]:
    """One Rauch-Tung-Striebel step back from sample ``k + 1`` to ``k``: the smoothed mean
    and covariance at ``k`` and the gain ``C_k`` (see :func:`smooth`)."""
    N = dynamics.null_space(x_prior_next)
    # the null space is filled with P⁻'s largest variance, not a unit one: any positive value
    # leaves the gain on the other directions unchanged, and a unit one next to variances of
    # 1e-9 (a gyro bias fixed by a long rest) conditioned the solve past float32's reach.
    # A jitter at round-off level keeps it defined where P⁻ is singular beyond the null space
    # (a repeated stamp, dt = 0, right after an exact prior): there P⁺ is singular in the
    # same directions and their gain is 0 either way
    d = P_prior_next.shape[-1]
    scale = jnp.max(jnp.diag(P_prior_next))
    jitter = 16 * d * jnp.finfo(P_prior_next.dtype).eps * scale
    S = P_prior_next + scale * matmul(N, N.T) + jitter * jnp.eye(d, dtype=N.dtype)
    limit = state_unroll_limit(S.dtype)
    L = cholesky(S, limit=limit)
    # C = P⁺ Φᵀ (P⁻)⁻¹, i.e. Cᵀ = (P⁻)⁻¹ Φ P⁺
    C = cho_solve(L, matmul(Phi_next, P_post), limit=limit).T
    x = x_post + matvec(C, x_next - x_prior_next)
    x, _ = dynamics.constrain(x, x)
    P = _symmetrize(P_post + matmul(matmul(C, P_next - P_prior_next), C.T))
    return x, P, C


def smooth(dynamics: DynamicsModel, result: FilterResult) -> SmootherResult:
    """Rauch-Tung-Striebel smoother over a filter run (``store="full"``), under a reverse scan.

    ``C_k = P⁺_k Φᵀ_{k+1} (P⁻_{k+1})⁻¹``, ``x^s_k = x⁺_k + C_k (x^s_{k+1} - x⁻_{k+1})``,
    ``P^s_k = P⁺_k + C_k (P^s_{k+1} - P⁻_{k+1}) C_kᵀ``, with the inverse applied by a
    Cholesky solve.  Directions the model declares covariance-free (its ``null_space``) are
    filled with ``P⁻``'s largest variance for the solve, which leaves the gain on every other
    direction unchanged, and a jitter of ``16 d ε max diag(P⁻)`` keeps it defined where ``P⁻`` is
    singular otherwise; the smoothed states are put back on their manifold.
    """
    if result.transition is None or result.P_post.ndim != 3:
        raise ValueError("smoothing needs a filter run with store='full'")

    def step(carry, xs):
        x, P, _ = _rts(dynamics, *xs, *carry)
        return (x, P), (x, P)

    xs = (
        result.x_post[:-1],
        result.P_post[:-1],
        result.x_prior[1:],
        result.P_prior[1:],
        result.transition[1:],
    )
    last = (result.x_post[-1], result.P_post[-1])
    _, (x, P) = lax.scan(step, last, xs, reverse=True)
    return SmootherResult(
        x=jnp.concatenate([x, last[0][None]]), P=jnp.concatenate([P, last[1][None]])
    )


class SmoothedRun(NamedTuple):
    """Output of :func:`filter_smooth`: what ``keep`` and ``keep_info`` chose to store of
    every sample (leading axis: samples), and the full mean and covariance at both ends.

    Attributes:
        kept: ``keep(x, P, M, u)`` at every sample, of the smoothed states (of the forward
            filter's posterior with ``smooth=False``).
        measurements: ``keep_info(info)`` of each measurement model's forward update at
            every sample (:class:`MeasurementInfo` without its sample axis in).
        loglik: the forward filter's innovation log-likelihood.
        x_first, P_first: the state and covariance at ``t[0]`` (smoothed, or filtered).
        x_final, P_final: at the last sample (the smoother's equal the filter's there).
        cross_first: ``Cov(x_0, x_N)`` (with ``cross=True`` and smoothing; else None).
    """

    kept: PyTree
    measurements: tuple[PyTree, ...]
    loglik: Float[Array, ""]
    x_first: Float[Array, " d"]
    P_first: Float[Array, "d d"]
    x_final: Float[Array, " d"]
    P_final: Float[Array, "d d"]
    cross_first: Float[Array, "d d"] | None = None


#: :func:`filter_smooth` smooths records of more samples than this by segments (below it,
#: storing every step's covariances costs less than running the filter twice)
SEGMENTED_FROM = 200_000


def _at(data: PyTree | Callable[[Array], PyTree], k: Array) -> PyTree:
    """Sample ``k`` of a pytree with leading axis ``n``, or ``data(k)`` of a function."""
    if callable(data):
        return data(k)
    return jax.tree.map(lambda a: lax.dynamic_index_in_dim(a, k, keepdims=False), data)


def _where(flag: Array, new: PyTree, old: PyTree) -> PyTree:
    return jax.tree.map(lambda a, b: jnp.where(flag, a, b), new, old)


def _zeros(shapes: PyTree, n: int) -> PyTree:
    return jax.tree.map(lambda s: jnp.zeros((n, *s.shape), s.dtype), shapes)


def _write(buffers: PyTree, values: PyTree, start: Array) -> PyTree:
    return jax.tree.map(
        lambda b, v: lax.dynamic_update_slice_in_dim(b, v, start, 0), buffers, values
    )


def _segments(
    n: int, size: int, body: Callable, carry: PyTree, buffers: PyTree, *, reverse: bool = False
) -> tuple[PyTree, PyTree]:
    """Run ``body(carry, start, length) -> (carry, values)`` over consecutive segments of
    ``size`` samples covering ``[0, n)`` (the last one shorter), in order or reversed, and
    write each segment's ``values`` (leading axis ``length``) into ``buffers`` in place."""
    count, tail = divmod(n, size)

    def full(j, state):
        carry, buffers = state
        start = j * size
        carry, values = body(carry, start, size)
        return carry, _write(buffers, values, start)

    def last(state):
        carry, buffers = state
        if tail == 0:
            return state
        carry, values = body(carry, jnp.asarray(count * size), tail)
        return carry, _write(buffers, values, count * size)

    state = (carry, buffers)
    if reverse:
        state = last(state)
        state = lax.fori_loop(0, count, lambda i, st: full(count - 1 - i, st), state)
    else:
        state = lax.fori_loop(0, count, full, state)
        state = last(state)
    return state


def filter_smooth(
    dynamics: DynamicsModel,
    measurements: tuple[MeasurementModel, ...],
    params: EKFParams,
    t: Float[Array, " n"],
    inputs: PyTree | Callable[[Array], PyTree],
    observations: tuple[Float[Array, "n _"] | Callable[[Array], Array], ...],
    *,
    keep: Callable[[Array, Array, Array | None, PyTree], PyTree],
    keep_info: Callable[[MeasurementInfo], PyTree] = lambda info: info,
    smooth: bool = True,
    cross: bool = False,
    segment: int | None = None,
) -> SmoothedRun:
    """Forward filter and RTS smoother over a record, storing only what ``keep`` asks for.

    :func:`filter` with ``store="full"`` and :func:`smooth` keep every step's covariances,
    about ``3 d²`` numbers a sample (2.5 kB for the attitude block, 25 GB over 10⁷ samples).
    Here each sample's smoothed mean ``x`` and covariance ``P`` are reduced by ``keep`` as
    soon as they are known, and each forward update's :class:`MeasurementInfo` by
    ``keep_info``.  A record of more than :data:`SEGMENTED_FROM` samples is smoothed by
    segments of ``segment`` samples (by default ``⌈√n⌉``): the forward pass stores the
    filter's state at the start of each segment only; the backward pass reruns each
    segment's filter from its start, storing that segment's steps, and smooths back through
    it.  The memory then grows as ``n`` times what ``keep`` and ``keep_info`` return (plus
    ``√n`` steps), for one more forward pass of arithmetic.  The numbers are the same
    either way (the same steps in the same order).  Inputs and observations may be given
    as functions of the sample index, so that what they are computed from need not be
    stored twice (the translation block's inputs from the attitude states).

    Args:
        dynamics, measurements, params, t: as for :func:`filter`.
        inputs: as for :func:`filter`, or a function ``inputs(k)`` giving sample ``k``'s.
        observations: as for :func:`filter`; each may also be a function of ``k``.
        keep: ``keep(x, P, M, u)`` of the state ``x`` and covariance ``P`` at a sample,
            ``M = Cov(x_k, x_N | all data)`` (with ``cross``; else None) and the sample's
            input ``u``; returns a pytree of arrays.
        keep_info: reduces one model's :class:`MeasurementInfo` at one sample.
        smooth: smooth (default), or keep the forward filter's posteriors.
        cross: also carry ``M_k``: the smoothed errors obey ``e_k = C_k e_{k+1}`` plus a
            term independent of ``e_{k+1..N}`` (``C_k``: the smoother's gain), so
            ``M_N = P_N`` and ``M_k = C_k M_{k+1}``.  For the σ of a difference of two
            states, such as the penetration (an unconstrained state only).
        segment: the segment length, samples (None: the default above; ``n`` or more: one
            segment, every step stored).

    Returns:
        A :class:`SmoothedRun`.
    """
    if len(observations) != len(measurements) or len(params.measurements) != len(measurements):
        raise ValueError("give one observation array and one MeasurementParams per model")
    t = jnp.asarray(t)
    n = t.shape[0]
    x0, P0 = jnp.asarray(params.x0), jnp.asarray(params.P0)
    zero = jnp.zeros((), dtype=x0.dtype)
    step = _step(dynamics, measurements, params, transition=smooth)

    def sample(k):
        dt = (t[k] - t[jnp.maximum(k - 1, 0)]).astype(x0.dtype)
        return dt, _at(inputs, k), tuple(_at(z, k) for z in observations)

    def forward_step(carry, k):
        dt, u, z = sample(k)
        new, (x_prior, P_prior, infos, Phi) = step(*carry, dt, u, z)
        return new, (u, x_prior, P_prior, infos, Phi)

    def kept_infos(infos):
        return tuple(keep_info(info) for info in infos)

    k0 = jnp.zeros((), jnp.int32)
    infos_shape = jax.eval_shape(forward_step, (x0, P0, zero), k0)[1][3]
    info_shapes = jax.eval_shape(kept_infos, infos_shape)
    kept_shape = jax.eval_shape(
        lambda: keep(x0, P0, P0 if cross and smooth else None, _at(inputs, k0))
    )
    kept_buffers = _zeros(kept_shape, n)

    if not smooth:

        def forward(state, start, length):
            def one(c, k):
                new, (u, _, _, infos, _) = forward_step(c[:3], k)
                first = _where(k == 0, new[:2], c[3:])
                return (*new, *first), (keep(*new[:2], None, u), kept_infos(infos))

            return lax.scan(one, state, start + jnp.arange(length))

        size = n if segment is None else max(1, min(int(segment), n))
        (x_f, P_f, total, x_1, P_1), (kept, infos) = _segments(
            n, size, forward, (x0, P0, zero, x0, P0), (kept_buffers, _zeros(info_shapes, n))
        )
        return SmoothedRun(kept, infos, total, x_1, P_1, x_f, P_f)

    size = segment if segment is not None else n if n <= SEGMENTED_FROM else math.isqrt(n - 1) + 1
    size = max(1, min(int(size), n))
    single = size == n
    count = -(-n // size)

    def run_segment(carry, start, length):
        """The filter over one segment from ``carry``: each step's input, prior, posterior
        and transition, and what ``keep_info`` keeps of its updates."""

        def one(c, k):
            new, (u, x_prior, P_prior, infos, Phi) = forward_step(c, k)
            return new, ((u, x_prior, P_prior, *new[:2], Phi), kept_infos(infos))

        return lax.scan(one, carry, start + jnp.arange(length))

    if single:  # every step stored in one pass
        (x_f, P_f, total), (stored, infos) = run_segment((x0, P0, zero), k0, n)
    else:  # only each segment's starting state
        starts = (jnp.zeros((count, *x0.shape), x0.dtype), jnp.zeros((count, *P0.shape), P0.dtype))

        def forward(state, start, length):
            carry, starts = state
            starts = _write(starts, jax.tree.map(lambda a: a[None], carry[:2]), start // size)
            carry, (_, infos) = run_segment(carry, start, length)
            return (carry, starts), infos

        ((x_f, P_f, total), starts), infos = _segments(
            n, size, forward, ((x0, P0, zero), starts), _zeros(info_shapes, n)
        )

    def backward(carry, start, length):
        if single:
            steps = stored
        else:  # rerun this segment's filter from its stored start
            first = jax.tree.map(lambda a: a[start // size], starts)
            _, (steps, _) = run_segment((*first, zero), start, length)
        index = start + jnp.arange(length)

        def one(c, ys):
            x_next, P_next, M_next, x_prior_next, P_prior_next, Phi_next = c
            k, u, x_prior, P_prior, x_post, P_post, Phi = ys
            x, P, C = _rts(
                dynamics, x_post, P_post, x_prior_next, P_prior_next, Phi_next, x_next, P_next
            )
            last = k == n - 1  # smoothed = filtered at the last sample
            x, P = _where(last, (x_post, P_post), (x, P))
            M = jnp.where(last, P_post, matmul(C, M_next)) if cross else None
            return (x, P, M, x_prior, P_prior, Phi), keep(x, P, M, u)

        return lax.scan(one, carry, (index, *steps), reverse=True)

    eye = jnp.eye(x0.shape[0], dtype=x0.dtype)
    init = (x0, eye, eye if cross else None, x0, eye, eye)
    (x_1, P_1, M_1, *_), kept = _segments(n, size, backward, init, kept_buffers, reverse=True)
    return SmoothedRun(kept, infos, total, x_1, P_1, x_f, P_f, M_1)
