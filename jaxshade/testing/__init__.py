"""Support for testing jaxshade (as ``numpy.testing`` is for numpy): used by ``tests/`` and
``experiments/`` alike, never by the library itself.

* :mod:`jaxshade.testing.visibility_oracle`: an independent ray-casting oracle for shadows and
  camera visibility, and :func:`~jaxshade.testing.visibility_oracle.oracle_check`, which
  compares a topology with it at random points;
* :mod:`jaxshade.testing.fuzz`: scene-document generators, corruptions and the end-to-end case
  runner of the fuzz tests and ``experiments/fuzz_campaign.py``;
* :mod:`jaxshade.testing.area_lights`: an area light moved in numpy, the independent side of
  the area-light derivative checks.

Nothing here imports JAX at module level (the fuzz case's JAX stage imports it when it runs);
hypothesis, a dev extra, only when a hypothesis-driven draw is made.
"""
