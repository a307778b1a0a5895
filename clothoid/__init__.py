"""Batched clothoid geometry in numpy: Fresnel integrals, clothoid evaluation, G1 and G2 fitting."""
