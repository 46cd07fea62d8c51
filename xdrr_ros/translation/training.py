# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""pix2pix training of one view's translator (paper Sec. III.C, Fig. 5-6) on the paired phantom dataset.

Losses (Isola et al.): generator ``BCE(D(x, G(x)), 1) + l1_weight * |G(x) - y|_1``, discriminator
``(BCE(D(x, y), 1) + BCE(D(x, G(x)), 0)) / 2``; the L1 term over the supervised target pixels only (NaN:
unsupervised, the strict hold-out of :class:`~.dataset.PairSampler`; the discriminator sees the generator's
own output there); Adam (lr 2e-4, beta1 0.5), constant for the first half of the
iterations then linearly to 0. Targets are DRR values in mm mapped to [-1, 1] by :func:`to_network` (0 mm ->
-1, ``DRR_SCALE_MM`` -> +1, clipped: only grazing silhouette pixels exceed it).

Runs on the GPU when torch sees one (CUDA), else on the CPU. A run lives in one folder: ``checkpoint.pt``
(everything needed to resume: both networks, both optimisers, the iteration, the random states, the
history), ``best.pt`` (the generator with the lowest validation L1, in mm, on the validation variants at
training levels), ``history.json`` and ``loss_curve.png``. Running again
with the same folder resumes where the checkpoint left off. Seeded: the same seed and data give the same run.
"""
from __future__ import annotations

import json
import pathlib
import time
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np

DRR_SCALE_MM = 24.0


@dataclass(frozen=True)
class TrainConfig:
    """Knobs of :func:`train`."""

    view: str = "pa"
    size: int = 128
    ngf: int = 24
    ndf: int = 32
    batch: int = 8
    iterations: int = 6000
    lr: float = 2e-4
    beta1: float = 0.5
    l1_weight: float = 100.0
    gan_weight: float = 1.0   # 0: L1 only (the discriminator is not trained)
    validate_every: int = 250
    seed: int = 0
    threads: int = 0          # torch threads; 0: all cores
    in_channels: int = 1      # the X-ray, plus the 3 channels of a shape prior (:mod:`.prior`)


def to_network(drr_mm):
    """DRR values (mm) -> the generator's [-1, 1] range."""
    return np.clip(2.0 * np.asarray(drr_mm, np.float32) / DRR_SCALE_MM - 1.0, -1.0, 1.0)


def make_generator(config):
    """The (untrained) generator of a :class:`TrainConfig`: down to 1x1 (depth log2 of the patch size)."""
    from .networks import UNetGenerator

    return UNetGenerator(in_channels=config.in_channels, ngf=config.ngf, depth=int(config.size).bit_length() - 1)


def from_network(y):
    """The generator's output -> DRR values (mm), >= 0."""
    return np.maximum((np.asarray(y, np.float32) + 1.0) * (0.5 * DRR_SCALE_MM), 0.0)


class _Run:
    """Networks, optimisers and bookkeeping of one training run."""

    def __init__(self, config, device):
        import torch

        from .networks import PatchDiscriminator, init_weights

        torch.manual_seed(config.seed)
        self.g = make_generator(config).to(device)
        self.d = PatchDiscriminator(in_channels=config.in_channels + 3, ndf=config.ndf).to(device)
        init_weights(self.g)
        init_weights(self.d)
        betas = (config.beta1, 0.999)
        self.opt_g = torch.optim.Adam(self.g.parameters(), lr=config.lr, betas=betas)
        self.opt_d = torch.optim.Adam(self.d.parameters(), lr=config.lr, betas=betas)
        self.iteration, self.best_val, self.history = 0, float("inf"), []

    def state(self, sampler_rng):
        import torch

        return {"g": self.g.state_dict(), "d": self.d.state_dict(), "opt_g": self.opt_g.state_dict(),
                "opt_d": self.opt_d.state_dict(), "iteration": self.iteration, "best_val": self.best_val,
                "history": self.history, "sampler_rng": sampler_rng.bit_generator.state,
                "torch_rng": torch.get_rng_state()}

    def load(self, state, sampler_rng):
        import torch

        self.g.load_state_dict(state["g"])
        self.d.load_state_dict(state["d"])
        self.opt_g.load_state_dict(state["opt_g"])
        self.opt_d.load_state_dict(state["opt_d"])
        self.iteration, self.best_val, self.history = state["iteration"], state["best_val"], state["history"]
        sampler_rng.bit_generator.state = state["sampler_rng"]
        torch.set_rng_state(state["torch_rng"].cpu())

    def set_lr(self, config):
        half = config.iterations // 2
        frac = 1.0 if self.iteration < half else max(0.0, (config.iterations - self.iteration) / max(half, 1))
        for opt in (self.opt_g, self.opt_d):
            for group in opt.param_groups:
                group["lr"] = config.lr * frac

    def step(self, x, y, config):
        """One pix2pix update on a batch -> (generator L1, generator GAN, discriminator) losses."""
        import torch
        import torch.nn.functional as F

        fake = self.g(x)
        supervised = torch.isfinite(y)
        loss_l1 = (fake - torch.nan_to_num(y)).abs()[supervised].mean()
        if not config.gan_weight:
            self.opt_g.zero_grad(set_to_none=True)
            (config.l1_weight * loss_l1).backward()
            self.opt_g.step()
            return float(loss_l1.detach()), 0.0, 0.0
        y = torch.where(supervised, y, fake.detach())   # the discriminator sees no unsupervised pixel as real
        self.opt_d.zero_grad(set_to_none=True)
        real_logit, fake_logit = self.d(x, y), self.d(x, fake.detach())
        loss_d = 0.5 * (F.binary_cross_entropy_with_logits(real_logit, torch.ones_like(real_logit))
                        + F.binary_cross_entropy_with_logits(fake_logit, torch.zeros_like(fake_logit)))
        loss_d.backward()
        self.opt_d.step()
        self.opt_g.zero_grad(set_to_none=True)
        logit = self.d(x, fake)
        loss_gan = F.binary_cross_entropy_with_logits(logit, torch.ones_like(logit))
        (config.gan_weight * loss_gan + config.l1_weight * loss_l1).backward()
        self.opt_g.step()
        return float(loss_l1.detach()), float(loss_gan.detach()), float(loss_d.detach())


def validation_l1_mm(generator, inputs, targets, batch=16):
    """Mean absolute error (mm) of the generator (eval mode) over a fixed set (NaN targets: not counted)."""
    import torch

    generator.eval()
    device = next(generator.parameters()).device
    errs = []
    with torch.no_grad():
        for i in range(0, len(inputs), batch):
            pred = from_network(generator(torch.from_numpy(inputs[i:i + batch]).to(device)).cpu().numpy())
            errs.append(np.nanmean(np.abs(pred - targets[i:i + batch]), axis=(1, 2, 3)))
    generator.train()
    return float(np.concatenate(errs).mean())


def plot_history(history, path):
    """Loss-curve picture: training L1 (mm) and validation L1 (mm), GAN losses."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    it = [h["iteration"] for h in history]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    a.plot(it, [h["train_l1_mm"] for h in history], label="train L1 (mm)")
    a.plot(it, [h["val_l1_mm"] for h in history], label="validation L1 (mm)")
    a.set_xlabel("iteration")
    a.legend()
    b.plot(it, [h["gan_g"] for h in history], label="G adversarial")
    b.plot(it, [h["gan_d"] for h in history], label="D")
    b.set_xlabel("iteration")
    b.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


class TrainedRun(NamedTuple):
    """What :func:`train` leaves: the run folder and the checkpoint's iteration it resumed from (None: a new
    run)."""

    folder: pathlib.Path
    resumed_from_iteration: int | None


def train(config, sampler, val_inputs, val_targets, out_dir, progress=True, init_generator=None):
    """Train (or resume) a run in ``out_dir`` -> :class:`TrainedRun`. ``sampler``: a PairSampler of the
    training pairs (its generator is part of the checkpoint), ``val_*``: a fixed validation set (mm),
    ``init_generator``: a generator state to start from (fine-tuning; ignored when resuming)."""
    import torch
    from tqdm import tqdm

    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if config.threads:
        torch.set_num_threads(config.threads)
    device = "cuda" if torch.cuda.is_available() else "cpu"
    run = _Run(config, device)
    ckpt = out / "checkpoint.pt"
    resumed_from = None
    if ckpt.exists():
        run.load(torch.load(ckpt, weights_only=False, map_location=device), sampler.rng)
        resumed_from = run.iteration
    elif init_generator is not None:
        run.g.load_state_dict(init_generator)
    window = []
    bar = tqdm(total=config.iterations, initial=run.iteration, desc=f"train {config.view}", disable=not progress)
    t0 = time.perf_counter() - (run.history[-1]["seconds"] if run.history else 0.0)   # seconds over all sessions
    while run.iteration < config.iterations:
        run.set_lr(config)
        x, y = sampler.batch(config.batch)
        window.append(run.step(torch.from_numpy(x).to(device), torch.from_numpy(to_network(y)).to(device), config))
        run.iteration += 1
        bar.update(1)
        if run.iteration % config.validate_every == 0 or run.iteration == config.iterations:
            val = validation_l1_mm(run.g, val_inputs, val_targets)
            w = np.mean(window, axis=0)
            run.history.append({"iteration": run.iteration, "train_l1_mm": float(w[0]) * 0.5 * DRR_SCALE_MM,
                                "gan_g": float(w[1]), "gan_d": float(w[2]), "val_l1_mm": val,
                                "seconds": time.perf_counter() - t0})
            window = []
            if val < run.best_val:
                run.best_val = val
                state = {k: v.cpu() for k, v in run.g.state_dict().items()}
                torch.save({"g": state, "iteration": run.iteration, "val_l1_mm": val}, out / "best.pt")
            torch.save(run.state(sampler.rng), out / "checkpoint.tmp")
            (out / "checkpoint.tmp").replace(ckpt)
            (out / "history.json").write_text(json.dumps({"config": asdict(config), "history": run.history}, indent=1))
            plot_history(run.history, out / "loss_curve.png")
            bar.set_postfix(val_l1_mm=f"{val:.3f}", best=f"{run.best_val:.3f}")
    bar.close()
    return TrainedRun(out, resumed_from)
