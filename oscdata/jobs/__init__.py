"""Orchestration: dataset generation with its worker pool and resume, deployments, sweeps and the
demo's stages (DESIGN.md's jobs layer). The command line calls jobs; jobs call the layers below."""
