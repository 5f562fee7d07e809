"""Baseline fields with an *unbounded* diffeomorphism of R^d in place of the bounded flow (torch only).

Everything but the flow is StableVectorField's: the chart ``z = chart(x)``, ``u = D^-1 z``, the latent
``y = D F(u)`` with ``y_dot = -kappa y`` and the exact pullback ``z_dot = -kappa D J_F(u)^-1 F(u)``
(docs/conventions.md, "The bounded flow and the field"). Only ``F`` differs: here it is a stack of coupling
layers defined on all of R^d, so it is not the identity outside the chart's domain, and a trajectory of the
pulled-back field can leave the domain (cross the antipode on S2, leave the +-pi ball of rotations) where the
chart wraps. That is what the comparison with the bounded flow measures: the latent system is globally stable
in R^d, the field on the manifold need not be.

Models (any group with tangent dimension d >= 2: SO3, SE2, SE3, S2):
- :class:`AffineCouplingField` -- RealNVP affine coupling layers with MLP conditioners (as in ImitationFlow).
- :class:`RFFCouplingField` -- affine coupling layers whose scale and translation are linear in fixed random
  Fourier features of the conditioning half (as in Euclideanizing Flows).
- :class:`VanillaINNField` -- NICE: additive coupling layers with MLP conditioners and a final learned diagonal
  scaling; the generic "unbounded invertible network" baseline for the SE(2)/SE(3) experiments.

``F(u) = G(u) - G(0)`` where ``G`` is the coupling stack, so ``F(0) = 0`` exactly (the target stays an
equilibrium) and ``F`` is still a diffeomorphism with ``J_F = J_G``. ``flow(u)`` returns ``F`` and ``J_F`` in
closed form (the coupling Jacobians are block triangular); ``inverse_flow`` is exact (coupling inverse).
The models are trained by ``liesvf.train.fit`` like StableVectorField; they are not exported to C++
(``export`` raises NotImplementedError); :func:`save` / :func:`load` keep them as torch files.
"""
from __future__ import annotations

import math
import os
from typing import Dict, List, Optional, Sequence, Tuple, Union

import torch
from torch import nn

from .field.file_format import atomic_write
from .field.model import ArrayLike, StableVectorField

Tensor = torch.Tensor


class _MLPConditioner(nn.Module):
    """``a [B, k] -> out [B, n]``: tanh MLP, its Jacobian ``[B, n, k]`` in closed form (tanh' = 1 - tanh^2).

    The last layer starts at zero, so every coupling layer starts as the identity.
    """

    def __init__(self, k: int, n: int, hidden: int, layers: int):
        super().__init__()
        sizes = [k] + [hidden] * layers
        self.hidden = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))
        self.out = nn.Linear(sizes[-1], n)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(self, a: Tensor, with_jacobian: bool) -> Tuple[Tensor, Optional[Tensor]]:
        jac = None
        for layer in self.hidden:
            a = torch.tanh(layer(a))
            if with_jacobian:
                lin = layer.weight if jac is None else layer.weight @ jac
                jac = (1.0 - a * a)[..., :, None] * lin
        y = self.out(a)
        return y, (self.out.weight @ jac if with_jacobian else None)


class _RFFConditioner(nn.Module):
    """``a [B, k] -> A phi(a) + c`` with fixed random Fourier features
    ``phi(a) = sqrt(2/M) cos(W a / l + b)``, ``W ~ N(0, I)``, ``b ~ U(0, 2 pi)`` (an RBF kernel of length scale
    ``l`` in the limit M -> inf). Only ``A`` and ``c`` are learned; they start at zero (identity layer).
    """

    def __init__(self, k: int, n: int, features: int, lengthscale: float):
        super().__init__()
        self.register_buffer("freq", torch.randn(features, k) / float(lengthscale))
        self.register_buffer("phase", torch.rand(features) * (2.0 * math.pi))
        self.out = nn.Linear(features, n)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)
        self.amplitude = math.sqrt(2.0 / features)

    def forward(self, a: Tensor, with_jacobian: bool) -> Tuple[Tensor, Optional[Tensor]]:
        arg = a @ self.freq.t() + self.phase
        y = self.out(self.amplitude * torch.cos(arg))
        if not with_jacobian:
            return y, None
        dphi = (-self.amplitude * torch.sin(arg))[..., :, None] * self.freq   # [B, M, k]
        return y, self.out.weight @ dphi


class _Coupling(nn.Module):
    """One coupling layer: ``y_c = x_c``; ``y_t = x_t * exp(s(x_c)) + t(x_c)`` (affine) or ``x_t + t(x_c)``
    (additive), with ``s = clamp * tanh(s_raw / clamp)`` so that one layer scales by at most ``exp(+-clamp)``.

    ``cond`` / ``trans`` are the index sets of the conditioning and the transformed coordinates.
    """

    def __init__(self, dim: int, cond: List[int], conditioner: nn.Module, affine: bool, clamp: float):
        super().__init__()
        trans = [i for i in range(dim) if i not in cond]
        self.register_buffer("cond", torch.tensor(cond, dtype=torch.long), persistent=False)
        self.register_buffer("trans", torch.tensor(trans, dtype=torch.long), persistent=False)
        order = cond + trans
        self.register_buffer("unperm", torch.tensor([order.index(i) for i in range(dim)], dtype=torch.long),
                             persistent=False)
        self.net = conditioner
        self.affine = affine
        self.clamp = float(clamp)
        self.m = len(trans)

    def _scale_shift(self, xc: Tensor, with_jacobian: bool):
        out, dout = self.net(xc, with_jacobian)
        if not self.affine:
            return None, out, None, dout
        th = torch.tanh(out[..., : self.m] / self.clamp)
        s = self.clamp * th
        ds = (1.0 - th * th)[..., :, None] * dout[..., : self.m, :] if with_jacobian else None
        return s, out[..., self.m:], ds, (dout[..., self.m:, :] if with_jacobian else None)

    def forward(self, x: Tensor, jac: Optional[Tensor]):
        """``x [B, d]``, ``jac [B, d, d]`` (the Jacobian so far, or None) -> ``(y, J_layer @ jac)``."""
        xc, xt = x[..., self.cond], x[..., self.trans]
        s, t, ds, dt = self._scale_shift(xc, jac is not None)
        if s is None:
            yt = xt + t
        else:
            e = torch.exp(s)
            yt = xt * e + t
        y = torch.cat([xc, yt], -1)[..., self.unperm]
        if jac is None:
            return y, None
        jc, jt = jac[..., self.cond, :], jac[..., self.trans, :]
        if s is None:
            dyt = dt @ jc + jt
        else:
            # d y_t = (x_t e ds/dx_c + dt/dx_c) dx_c + diag(e) dx_t
            dyt = ((xt * e)[..., :, None] * ds + dt) @ jc + e[..., :, None] * jt
        return y, torch.cat([jc, dyt], -2)[..., self.unperm, :]

    def inverse(self, y: Tensor) -> Tensor:
        yc, yt = y[..., self.cond], y[..., self.trans]
        s, t, _, _ = self._scale_shift(yc, False)
        xt = yt - t if s is None else (yt - t) * torch.exp(-s)
        return torch.cat([yc, xt], -1)[..., self.unperm]


class CouplingFlowField(StableVectorField):
    """StableVectorField with ``F`` = a stack of coupling layers on R^d (see the module docstring).

    Args:
        group, target, bounds: as StableVectorField (the chart and D are the same).
        blocks: number of coupling layers; they alternate which coordinates condition (even / odd indices).
        coupling: "affine" (RealNVP) or "additive" (NICE).
        conditioner: "mlp" (``hidden`` x ``layers`` tanh MLP) or "rff" (``features`` random Fourier features of
            length scale ``lengthscale``, in normalised units u).
        clamp: bound on each affine layer's log-scale.
        final_scale: a learned diagonal scaling ``exp(log_scale)`` after the stack (NICE's last layer).
        latent_rates, latent_speed, speed_factor: the latent dynamics, as StableVectorField.
    """

    model_name = "coupling"

    def __init__(self, group: str, target: Optional[ArrayLike] = None, bounds: Optional[ArrayLike] = None,
                 hidden: int = 32, layers: int = 2, blocks: int = 4, coupling: str = "affine",
                 conditioner: str = "mlp", features: int = 64, lengthscale: float = 0.3, clamp: float = 2.0,
                 final_scale: bool = False, latent_rates: Optional[ArrayLike] = None,
                 latent_speed: Optional[float] = None, speed_factor: Optional[Sequence[float]] = None):
        super().__init__(group, target=target, bounds=bounds, hidden=hidden, layers=layers, steps=1,
                         latent_rates=latent_rates, latent_speed=latent_speed, speed_factor=speed_factor,
                         flow="euler")
        # The bounded flow's parameters are not used: drop them so the optimiser and state_dict see only ours.
        del self.psi
        del self.gamma_logit
        if self.dim < 2:
            raise ValueError(f"coupling layers need a tangent dimension >= 2 ({self.group} has {self.dim})")
        if coupling not in ("affine", "additive"):
            raise ValueError(f"coupling must be 'affine' or 'additive', got {coupling!r}")
        if conditioner not in ("mlp", "rff"):
            raise ValueError(f"conditioner must be 'mlp' or 'rff', got {conditioner!r}")
        if int(blocks) < 1 or int(features) < 1 or not (lengthscale > 0) or not (clamp > 0):
            raise ValueError("blocks and features must be >= 1, lengthscale and clamp > 0")
        self.blocks, self.coupling, self.conditioner = int(blocks), coupling, conditioner
        self.features, self.lengthscale, self.clamp = int(features), float(lengthscale), float(clamp)
        self.final_scale = bool(final_scale)
        d = self.dim
        layers_ = []
        for k in range(self.blocks):
            cond = [i for i in range(d) if i % 2 == k % 2]
            n = (d - len(cond)) * (2 if coupling == "affine" else 1)
            net = (_MLPConditioner(len(cond), n, self.hidden, self.layers) if conditioner == "mlp"
                   else _RFFConditioner(len(cond), n, self.features, self.lengthscale))
            layers_.append(_Coupling(d, cond, net, coupling == "affine", self.clamp))
        self.couplings = nn.ModuleList(layers_)
        if self.final_scale:
            self.log_scale = nn.Parameter(torch.zeros(d))

    # ---------------------------------------------------------------------------------------------------
    def _g(self, u: Tensor, with_jacobian: bool):
        jac = None
        if with_jacobian:
            jac = torch.eye(self.dim, dtype=u.dtype).expand(*u.shape[:-1], self.dim, self.dim)
        for layer in self.couplings:
            u, jac = layer(u, jac)
        if self.final_scale:
            e = torch.exp(self.log_scale).to(u.dtype)
            u = u * e
            if jac is not None:
                jac = e[:, None] * jac
        return u, jac

    def flow(self, u: Tensor, with_jacobian: bool = True):
        """F(u) = G(u) - G(0) [B, d] and J_F(u) [B, d, d] (None if not asked for), normalised coordinates."""
        g0, _ = self._g(torch.zeros(1, self.dim, dtype=u.dtype), False)
        g, jac = self._g(u, with_jacobian)
        return g - g0[0], jac

    def inverse_flow(self, y_u: Tensor, tol: float = 0.0, max_iter: int = 0) -> Tensor:
        """F^-1 exactly (the coupling inverses in reverse order); ``tol``/``max_iter`` are ignored."""
        g0, _ = self._g(torch.zeros(1, self.dim, dtype=y_u.dtype), False)
        x = y_u + g0[0]
        if self.final_scale:
            x = x * torch.exp(-self.log_scale).to(x.dtype)
        for layer in reversed(self.couplings):
            x = layer.inverse(x)
        return x

    # ---------------------------------------------------------------------------------------------------
    def config(self) -> dict:
        """Constructor arguments (JSON-serialisable) plus ``model``, the class name (see :func:`from_config`)."""
        return {"model": type(self).__name__, "group": self.group, "target": self._target.numpy().tolist(),
                "bounds": list(self.bounds) or None, "hidden": self.hidden, "layers": self.layers,
                "blocks": self.blocks, "coupling": self.coupling, "conditioner": self.conditioner,
                "features": self.features, "lengthscale": self.lengthscale, "clamp": self.clamp,
                "final_scale": self.final_scale, **self._latent_config()}

    def export(self, path) -> None:
        raise NotImplementedError(f"{type(self).__name__} is a torch-only baseline: it has no C++ file format "
                                  "(use liesvf.baselines.save)")

    @property
    def gamma(self):
        raise AttributeError(f"{type(self).__name__} has no Lipschitz certificate (gamma)")

    def psi_scale(self):
        raise AttributeError(f"{type(self).__name__} has no bounded flow (psi_scale)")


class AffineCouplingField(CouplingFlowField):
    """RealNVP affine coupling layers with MLP conditioners (the ImitationFlow-style baseline)."""

    model_name = "affine"

    def __init__(self, group: str, target: Optional[ArrayLike] = None, bounds: Optional[ArrayLike] = None,
                 hidden: int = 32, layers: int = 2, blocks: int = 4, clamp: float = 2.0, **unused):
        latent = _latent(unused)
        _no_extra(unused, ("coupling", "conditioner", "final_scale", "features", "lengthscale"))
        super().__init__(group, target, bounds, hidden=hidden, layers=layers, blocks=blocks, coupling="affine",
                         conditioner="mlp", clamp=clamp, **latent)


class RFFCouplingField(CouplingFlowField):
    """Affine coupling layers with random-Fourier-feature conditioners (the Euclideanizing-Flows baseline)."""

    model_name = "rff"

    def __init__(self, group: str, target: Optional[ArrayLike] = None, bounds: Optional[ArrayLike] = None,
                 blocks: int = 6, features: int = 64, lengthscale: float = 0.3, clamp: float = 2.0, **unused):
        latent = _latent(unused)
        _no_extra(unused, ("coupling", "conditioner", "final_scale", "hidden", "layers"))
        super().__init__(group, target, bounds, blocks=blocks, coupling="affine", conditioner="rff",
                         features=features, lengthscale=lengthscale, clamp=clamp, **latent)


class VanillaINNField(CouplingFlowField):
    """NICE: additive coupling layers with MLP conditioners and a final learned diagonal scaling."""

    model_name = "inn"

    def __init__(self, group: str, target: Optional[ArrayLike] = None, bounds: Optional[ArrayLike] = None,
                 hidden: int = 32, layers: int = 2, blocks: int = 4, **unused):
        latent = _latent(unused)
        _no_extra(unused, ("coupling", "conditioner", "final_scale", "features", "lengthscale", "clamp"))
        super().__init__(group, target, bounds, hidden=hidden, layers=layers, blocks=blocks, coupling="additive",
                         conditioner="mlp", final_scale=True, **latent)


def _latent(unused: dict) -> dict:
    """Take the latent-dynamics arguments (StableVectorField's latent_rates, latent_speed, speed_factor) out of
    ``unused``."""
    return {k: unused.pop(k) for k in ("latent_rates", "latent_speed", "speed_factor") if k in unused}


def _no_extra(unused: dict, allowed: Tuple[str, ...]) -> None:
    # config() writes every field of CouplingFlowField; a subclass fixes some of them and ignores those.
    extra = set(unused) - set(allowed)
    if extra:
        raise TypeError(f"unexpected arguments: {', '.join(sorted(extra))}")


#: Baselines by short name (what the experiments call them).
BASELINES: Dict[str, type] = {"affine": AffineCouplingField, "rff": RFFCouplingField, "inn": VanillaINNField}
_CLASSES = {cls.__name__: cls for cls in (CouplingFlowField, AffineCouplingField, RFFCouplingField, VanillaINNField)}


def from_config(config: dict) -> CouplingFlowField:
    """Rebuild a baseline (untrained) from its ``config()``."""
    config = dict(config)
    name = config.pop("model", None)
    if name not in _CLASSES:
        raise ValueError(f"not a baseline config (model = {name!r}); expected one of {', '.join(_CLASSES)}")
    return _CLASSES[name](**config)


def save(model: CouplingFlowField, path: Union[str, os.PathLike]) -> None:
    """Write ``{"config", "state_dict"}`` with torch.save, atomically (the RFF features are in the state)."""
    state = {"config": model.config(), "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
             "dtype": str(model.dtype)}
    atomic_write(path, lambda tmp: torch.save(state, tmp))


def load(path: Union[str, os.PathLike]) -> CouplingFlowField:
    """Read a file written by :func:`save` (ValueError if it is not one)."""
    try:
        state = torch.load(os.fspath(path), map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as exc:  # torch raises several types for a corrupt zip
        raise ValueError(f"{path}: not a baseline file ({exc})") from exc
    if not isinstance(state, dict) or "config" not in state or "state_dict" not in state:
        raise ValueError(f"{path}: not a baseline file")
    model = from_config(state["config"])
    if state.get("dtype") == "torch.float64":
        model = model.double()
    model.load_state_dict(state["state_dict"])
    return model.eval()
