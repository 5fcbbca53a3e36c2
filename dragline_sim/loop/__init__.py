"""Close the loop with measured data: residual -> missing effect -> model with it -> error
before and after.

The pieces, each small and pure:

- :mod:`~dragline_sim.loop.dataset`: a measured dataset (``dataset.toml`` + a CSV table of
  conditions and outcomes, with units and a declared description of how it was obtained);
- :mod:`~dragline_sim.loop.model`: what a model that should explain it offers the loop (its
  declared parameters, calibrated first, and a library of candidate effects);
- :mod:`~dragline_sim.loop.fit`: least-squares fits, cross-validated (leave-one-out for small
  sets) held-out predictions and the information criterion (AICc);
- :mod:`~dragline_sim.loop.residuals`: the residuals' structure against every condition
  (trend, curvature, spread);
- :mod:`~dragline_sim.loop.decide`: the stated decision rule that picks an effect or
  "none supported", guarded against false discovery;
- :mod:`~dragline_sim.loop.report`: the Markdown report, its plots and ``figures.json``;
- :mod:`~dragline_sim.loop.models`: the models the CLI knows (stereo ranging, the Newlands
  bucket payload).

``dragline loop run DATASET`` runs it; docs/loop.md describes the dataset and report formats.
"""
