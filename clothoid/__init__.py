"""Batched clothoid geometry in numpy: Fresnel integrals, clothoid evaluation, G1 and G2 fitting.

Public API:

* :func:`fresnel_cs` - normalized Fresnel integrals (C, S).
* :func:`generalized_fresnel` - X_k, Y_k(a, b, c) = int_0^1 t^k cos|sin(a/2 t^2 + b t + c) dt.
* :class:`Clothoid` - immutable clothoid arc(s) with :meth:`Clothoid.evaluate`.
* :func:`fit_g1` - G1 Hermite interpolation by one clothoid (Bertolazzi & Frego 2015).
* :func:`fit_g2` / :class:`G2Result` - G2 Hermite interpolation by three clothoids
  (Bertolazzi & Frego 2018).
* :func:`wrap_angle` - an angle reduced exactly to (-pi, pi] (the project's one angle wrap).

All functions take floats or numpy arrays (broadcast together) and loop over problems only
inside numpy.
"""
from clothoid._args import wrap_angle
from clothoid.curve import Clothoid
from clothoid.fresnel import fresnel_aux, fresnel_cs, generalized_fresnel
from clothoid.g1 import fit_g1
from clothoid.g2 import G2Result, fit_g2

__all__ = ["fresnel_cs", "fresnel_aux", "generalized_fresnel", "Clothoid", "fit_g1", "fit_g2", "G2Result", "wrap_angle"]
