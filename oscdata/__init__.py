"""oscdata: simulated robot datasets, β-VAE latent spaces and oscillating latent drives."""

from __future__ import annotations

__version__ = "0.1.0"
