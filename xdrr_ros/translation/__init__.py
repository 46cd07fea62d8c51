# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""X-ray -> DRR translation (paper Sec. III.C): per-vertebra patch extraction, the paired phantom dataset
with augmentation and appearance randomisation, the pix2pix networks (U-Net generator, PatchGAN
discriminator), training, and inference with the shipped weights (:class:`Translator`)."""
