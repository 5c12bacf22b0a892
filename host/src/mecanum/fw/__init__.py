"""The firmware core seen from the host: cffi binding, fixed-point conversions, golden vectors.

- :mod:`mecanum.fw.core`: ``load()`` opens ``build/host/libmeccore.so`` (``make fw-lib``) with
  declarations generated from the core's public headers.
- :mod:`mecanum.fw.q`: SI doubles to and from the Q-formats of ``mec_fix.h``.
- :mod:`mecanum.fw.vectors`: ``python -m mecanum.fw.vectors --out build/vectors`` writes the
  golden vectors of the double-precision model (format in docs/verification.md).
"""
