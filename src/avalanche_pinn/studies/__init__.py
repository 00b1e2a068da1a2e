"""Studies built on finished runs' saved files: seed statistics over any sweep folder, ensembles of disjoint seed
groups, and the results/<study>/ artifacts (manifest.json, CSVs, a generated report.md).

Nothing here trains a network or is imported by the training side; everything reads the output contract
(metrics.json, summary.csv) or a committed CSV.
"""
