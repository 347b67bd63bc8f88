"""The β-VAE of Eq. 1–5: MLP encoder, decoder conditioned on the action, optional performance predictor."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TypedDict, cast

import torch
import torch.nn.functional as F
from torch import nn

from ..errors import OscError
from ..windows import WindowSpec
from .config import Activation, ModelConfig

_ACT: dict[Activation, type[nn.Module]] = {Activation.ELU: nn.ELU, Activation.RELU: nn.ReLU,
                                           Activation.TANH: nn.Tanh, Activation.SILU: nn.SiLU}


class ModelDimsDict(TypedDict):
    """:class:`ModelDims` as plain data (the ``dims`` of ``config.json``)."""

    history: int
    input_features: int
    target_steps: int
    target_features: int
    action_dim: int
    contact_steps: int
    contact_feet: int


@dataclass(frozen=True)
class ModelDims:
    """Tensor shapes the network maps between, all fixed by the window spec."""

    history: int
    input_features: int
    target_steps: int
    target_features: int
    action_dim: int
    contact_steps: int
    contact_feet: int

    @classmethod
    def from_spec(cls, spec: WindowSpec) -> ModelDims:
        """Shapes of X_k (N, Fin), X_k^+ (M+1, Ftgt), a_k (A,) and S_k (J, C) for ``spec``."""
        layout = spec.layout
        return cls(
            history=spec.history,
            input_features=sum(spec.feature_width(n) for n in spec.inputs),
            target_steps=spec.horizon + 1,
            target_features=sum(spec.feature_width(n) for n in spec.targets),
            action_dim=layout.field(spec.action).size,
            contact_steps=spec.contact_horizon,
            contact_feet=layout.field(spec.contact).size if spec.contact else 0,
        )

    def to_dict(self) -> ModelDimsDict:
        """Plain data."""
        return cast(ModelDimsDict, asdict(self))


def mlp(sizes: list[int], activation: Activation) -> nn.Sequential:
    """Linear layers of ``sizes`` with ``activation`` between them (none after the last)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(_ACT[activation]())
    return nn.Sequential(*layers)


@dataclass
class VAEOutput:
    """One forward pass: posterior parameters, the sample, the reconstruction and contact logits."""

    mu: torch.Tensor
    logvar: torch.Tensor
    z: torch.Tensor
    y: torch.Tensor
    contact_logits: torch.Tensor | None


class BetaVAE(nn.Module):
    """Encoder g_enc(X_k) → (μ, log σ²); decoder g_dec(z ⊕ a_k) → X̂_k^+; predictor g_pp(z) → Ŝ_k logits.

    The decoder takes any latent, so drive signals can overwrite dimensions of z before decoding.
    """

    def __init__(self, config: ModelConfig, dims: ModelDims) -> None:
        super().__init__()
        config.validate()
        self.config, self.dims = config, dims
        latent = config.latent_dim
        self.encoder = mlp([dims.history * dims.input_features, *config.encoder_hidden, 2 * latent], config.activation)
        self.decoder = mlp([latent + dims.action_dim, *config.decoder_hidden, dims.target_steps * dims.target_features],
                           config.activation)
        self.predictor = (mlp([latent, *config.predictor_hidden, dims.contact_steps * dims.contact_feet],
                              config.activation) if config.predictor_hidden is not None else None)

    @property
    def latent_dim(self) -> int:
        """Dimension of z."""
        return self.config.latent_dim

    @property
    def has_predictor(self) -> bool:
        """Whether the model has a performance predictor."""
        return self.predictor is not None

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(μ, log σ²), each ``(B, latent)``, of normalised windows ``(B, N, Fin)`` or ``(B, N·Fin)``."""
        h = self.encoder(x.reshape(x.shape[0], -1))
        mu, logvar = h.chunk(2, dim=-1)
        return mu, logvar

    @staticmethod
    def sample(mu: torch.Tensor, logvar: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """z = μ + σ·ε with ε ~ N(0, I) drawn from ``generator``."""
        eps = torch.randn(mu.shape, generator=generator, dtype=mu.dtype, device=mu.device)
        return mu + torch.exp(0.5 * logvar) * eps

    def decode(self, z: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """Normalised X̂_k^+ ``(B, M+1, Ftgt)`` from latents ``(B, latent)`` and normalised actions ``(B, A)``."""
        y = self.decoder(torch.cat([z, a], dim=-1))
        return y.reshape(z.shape[0], self.dims.target_steps, self.dims.target_features)

    def predict_contacts(self, z: torch.Tensor) -> torch.Tensor:
        """Contact logits ``(B, J, C)`` of the performance predictor g_pp(z)."""
        if self.predictor is None:
            raise OscError("this model has no performance predictor (trained without contact targets)")
        return self.predictor(z).reshape(z.shape[0], self.dims.contact_steps, self.dims.contact_feet)

    def forward(self, x: torch.Tensor, a: torch.Tensor, *, sample: bool = True,
                generator: torch.Generator | None = None) -> VAEOutput:
        """Encode, sample (or take z = μ with ``sample=False``), decode and predict contacts."""
        mu, logvar = self.encode(x)
        z = self.sample(mu, logvar, generator) if sample else mu
        contact = self.predict_contacts(z) if self.predictor is not None else None
        return VAEOutput(mu, logvar, z, self.decode(z, a), contact)


def kl_divergence(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """D_KL[N(μ, σ²) ‖ N(0, I)] summed over latent dimensions, averaged over the batch."""
    return 0.5 * torch.sum(mu.square() + logvar.exp() - 1.0 - logvar, dim=-1).mean()


def vae_loss(out: VAEOutput, y: torch.Tensor, contact: torch.Tensor | None, *, beta: float,
             gamma: float) -> dict[str, torch.Tensor]:
    """Eq. 3 (MSE + β·KL) plus Eq. 5's γ·BCE when the model predicts contacts; returns every term."""
    recon = F.mse_loss(out.y, y)
    kl = kl_divergence(out.mu, out.logvar)
    total = recon + beta * kl
    terms = {"recon": recon, "kl": kl}
    if out.contact_logits is not None and contact is not None:
        bce = F.binary_cross_entropy_with_logits(out.contact_logits, contact.to(out.contact_logits.dtype))
        total = total + gamma * bce
        terms["bce"] = bce
    terms["loss"] = total
    return terms
