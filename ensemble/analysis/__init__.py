"""From Poincare records to labels: period detection, steady state, chaos indicators,
spectra, classification, result tables."""
