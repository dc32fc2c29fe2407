"""Application layer: the ``jaxcrash`` command line and everything only it needs — input files
(:mod:`.inputs`: fit cases, scenarios, the data root), outputs (:mod:`.outputs`: checked
before any work, written all or none), and one module per command family with its reports
and plots:

- :mod:`.measured`: ``jaxcrash info`` and ``jaxcrash pulse`` (measured tests);
- :mod:`.fitting`: ``jaxcrash fit`` and ``jaxcrash demo`` (with :mod:`.fit_cases`);
- :mod:`.compare`: ``jaxcrash compare`` (the rigid-barrier case of :mod:`.barrier_case`);
- :mod:`.simulate`: ``jaxcrash simulate`` (with :mod:`.scenarios`);
- :mod:`.cli`: the parser, ``main`` and the one-line error contract.

The library (models, io, signal, fit, contour) never imports this package, nor matplotlib.
"""
