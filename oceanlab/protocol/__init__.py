"""The paper's benchmark protocol: forecasters scored on a split (sec. VI-B) and the glider
mission benchmark (sec. VI-C).

``inputs`` (a split's videos and a bundle's forecasters named by plain values, for units of
work), ``stats`` (sufficient statistics of one model on one video, cached), ``evaluation``
(``evaluate`` and ``evaluate_units`` -> a results Dataset over (model, lead)), ``results``
(that Dataset to and from JSON and NetCDF) and ``missions`` (the mission benchmark: the
planners of ``oceanlab.planning`` on each model's forecasts against perfect knowledge).

This is the layer that loads bundles and builds forecasters; ``oceanlab.planning`` below it
works on arrays and Forecasts only. Import the submodules directly.
"""
