"""The interactive atlas of a run folder (``atlas.html``): regime maps and bifurcation
diagrams whose cells and points answer a hover with their variant's label and parameters
and a click with that variant's orbit, Poincare section, spectrum and time history.

- ``cells``: what each map and diagram shows, one row per cell or point (pandas only);
- ``details``: the per-variant data files the page loads on demand (``atlas_data/``);
- ``page``: the Bokeh document, and ``atlas.html`` written from it;
- ``inspect``: one variant re-run alone with its histories, for the panel of a run that
  recorded none.
"""
