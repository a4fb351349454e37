"""Bridges to third-party simulators.

Each bridge is a subpackage behind its own extra and is imported explicitly (nothing here is
imported by ``import quadmpc``):

* :mod:`quadmpc.integrations.rotorpy` — fly any quadmpc controller in RotorPy
  (``pip install "quadmpc[rotorpy]"``).
"""
