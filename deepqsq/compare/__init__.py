"""Comparison runs: variants x seeds of a config, on a local process pool or Ray.

:func:`deepqsq.compare.spec.load_spec` reads a spec, :func:`deepqsq.compare.run.run_comparison`
executes the missing runs with a backend (:mod:`deepqsq.compare.backends`) and writes
``comparison.csv``, ``comparison.md`` and plots. See docs/compare.md.
"""
