"""Close the loop with measured data: residual -> missing effect -> model with it -> error
before and after, and what is still unexplained.

The pieces, each small and pure:

- :mod:`~dragline_sim.loop.dataset`: a measured dataset (``dataset.toml`` + a CSV table of
  conditions and outcomes, with units and a declared description of how it was obtained;
  its keys checked);
- :mod:`~dragline_sim.loop.model`: what a model that should explain it offers the loop (its
  declared parameters, calibrated first, a library of candidate effects, its noise scale);
- :mod:`~dragline_sim.loop.fit`: weighted (and optionally robust) least-squares fits,
  cross-validated held-out predictions and the information criterion (AICc);
- :mod:`~dragline_sim.loop.scoring`: per-row held-out losses, the metric, the Wilcoxon test;
- :mod:`~dragline_sim.loop.residuals`: the residuals' structure against every condition
  (bias, trend, curvature, spread; Holm-corrected);
- :mod:`~dragline_sim.loop.unexplained`: the structure the final model leaves and what an
  empirical term in each variable would gain;
- :mod:`~dragline_sim.loop.decide`: forward selection under the stated decision rule, ties,
  and the verdict, guarded against false discovery;
- :mod:`~dragline_sim.loop.report`: the Markdown report, its plots and ``figures.json``;
- :mod:`~dragline_sim.loop.models`: the models found through the ``dragline.loop_models``
  entry point (the Newlands bucket payload and the triaxial friction here; the stereo rig's in
  ``dragline_perception.loop_models``).

``dragline loop run DATASET`` runs it; docs/loop.md describes the dataset and report formats.
"""
